"""The run matrix of the reproduction and a worker that runs one entry."""

from __future__ import annotations

import contextlib
import functools
import math
import multiprocessing as mp
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from ..config import resolve
from ..runner import run
from ..surface import Surface
from . import claims as claims_mod

PAPER_CONTROLLERS = ("smc", "smc-sat", "iansmc", "nnsmc")
BASELINES = ("lqr", "stsmc")
ALL_CONTROLLERS = PAPER_CONTROLLERS + BASELINES
FAIR_TUNED = ("iansmc", "nnsmc")  # run again with their `tuned` design: the set the claims are judged on
SCENARIOS = ("none", "matched", "unmatched")
MASS_SCALES = (0.8, 1.2)
PLANTS = ("analytic", "mujoco")


@dataclass(frozen=True)
class RunSpec:
    controller: str
    plant: str
    scenario: str
    mass_scale: float
    design: str = "default"
    variant: str = "default"  # "printed-switching": sign(S) as eq. 18/34; "printed-adaptation": eq. 29's sign
    sets: tuple[tuple[str, Any], ...] = ()

    @property
    def run_id(self) -> str:
        tag = "" if self.design == "default" else f"-{self.design}"
        tag += "" if self.variant == "default" else f"-{self.variant}"
        return f"{self.controller}{tag}-{self.scenario}-m{self.mass_scale:g}-{self.plant}"


def run_matrix() -> list[RunSpec]:
    """Every run of the reproduction."""
    specs = [RunSpec(c, p, s, ms) for c in ALL_CONTROLLERS for s in SCENARIOS for ms in MASS_SCALES for p in PLANTS]
    # The fair comparison (docs/fairness.md): the NN controllers with SMC's reaching authority and their tuned networks.
    specs += [RunSpec(c, p, s, ms, design="tuned") for c in FAIR_TUNED for s in SCENARIOS for ms in MASS_SCALES for p in PLANTS]
    # The paper's printed surface (alpha1 = 2/L², alpha2 = 1), forced past the admissibility check.
    specs += [RunSpec(c, p, "none", 1.2, design="paper") for c in PAPER_CONTROLLERS for p in PLANTS]
    # The printed switching function sign(S) for the NN controllers (claim 4).
    specs += [RunSpec(c, p, s, 1.2, variant="printed-switching", sets=(("switch", "sign"),))
              for c in ("iansmc", "nnsmc") for s in ("none", "matched") for p in PLANTS]
    # The printed sign of the adaptation law eq. 29.
    specs += [RunSpec("iansmc", p, "matched", 1.2, variant="printed-adaptation", sets=(("adapt_sign", "printed"),))
              for p in PLANTS]
    # Faults (robustness table): every controller, analytic plant, matched scenario, mass x1.2.
    specs += [RunSpec(c, "analytic", "matched", 1.2, variant=f"fault-{name}", sets=sets)
              for name, (sets, _) in FAULTS.items() for c in ALL_CONTROLLERS]
    # NNSMC as the paper implies it (Fig. 14): its tuned network learns the nominal model's ueq (docs/fairness.md §6).
    specs += [RunSpec("nnsmc", p, s, ms, design="tuned", variant=MODEL_TARGET, sets=MODEL_TARGET_SETS)
              for s in SCENARIOS for ms in MASS_SCALES for p in PLANTS]
    specs += [RunSpec("nnsmc", "analytic", "matched", 1.2, design="tuned", variant=f"{MODEL_TARGET}-fault-{name}",
                      sets=MODEL_TARGET_SETS + sets) for name, (sets, _) in FAULTS.items()]
    return specs


SPREAD_CASES = 16  # chosen: randomised plants per controller and scenario for the resolution of ties
SPREAD_SEED = 0


def spread_specs(n: int = SPREAD_CASES, seed: int = SPREAD_SEED) -> list[RunSpec]:
    """The fair designs (:data:`nnsmc.report.claims.FAIR_DESIGN`) on ``n`` randomised plants in the
    perturbed scenarios, analytic plant: the spread the resolution of ties is drawn from.  Case
    ``i`` is the same for every controller (paired): its true masses x ``U(0.8, 1.2)`` and its
    disturbance phase ``U(0, 2 pi)``, from one seeded generator (all ``chosen``)."""
    rng = np.random.default_rng(seed)
    cases = [(round(float(rng.uniform(0.8, 1.2)), 12), float(rng.uniform(0.0, 2.0 * math.pi))) for _ in range(n)]
    return [RunSpec(c, "analytic", s, ms, design=claims_mod.FAIR_DESIGN.get(c, "default"), variant=f"spread{i:03d}",
                    sets=(("d2_phase", phase),))
            for i, (ms, phase) in enumerate(cases) for c in PAPER_CONTROLLERS for s in ("matched", "unmatched")]


def execute_record(args: tuple[RunSpec, float, int]) -> dict[str, Any]:
    """:func:`execute` of ``(spec, duration, seed)`` without files, and without the trajectory (what a
    worker sends back through the pipe)."""
    spec, duration, seed = args
    rec = execute(spec, None, duration, seed)
    return {k: v for k, v in rec.items() if not k.startswith("_")}


MODEL_TARGET = claims_mod.MODEL_TARGET  # the NNSMC variant whose network learns eq. 8 on the nominal model
MODEL_TARGET_SETS: tuple[tuple[str, Any], ...] = (("target", "model"),)


# Fault presets of the robustness table: (parameters, description).  Chosen, not from the paper.
FAULTS: dict[str, tuple[tuple[tuple[str, Any], ...], str]] = {
    "noise": ((("noise_y", 0.001), ("noise_ydot", 0.01), ("noise_theta", 0.002), ("noise_thetadot", 0.02)),
              "sensor noise: sigma = 1 mm, 1 cm/s, 2 mrad, 20 mrad/s"),
    "delay": ((("delay", 0.02),), "measurement delay 20 ms"),
    "gain-loss": ((("gain", 0.5), ("fault_time", 5.0)), "actuator loses half its gain at t = 5 s"),
    "force-limit": ((("force_limit", 80.0),), "actuator limited to 80 N throughout"),
    "push-cart": ((("push_force", 100.0), ("push_time", 10.0), ("push_duration", 0.1)),
                  "push of 100 N for 0.1 s on the cart at t = 10 s"),
    "push-bob": ((("push_force", 20.0), ("push_time", 10.0), ("push_duration", 0.05), ("push_at", "bob")),
                 "push of 20 N for 0.05 s on the bob at t = 10 s"),
}


_shared: Any = None  # the reproduction's worker processes (:func:`shared_pool`), or None


@contextlib.contextmanager
def shared_pool(workers: int) -> Iterator[Any]:
    """Within the block, every :func:`start_jobs` (so :func:`run_jobs` and :func:`pool_map_async`) with
    more than one worker runs in one set of ``workers`` spawned processes.

    A worker costs about 1 s of CPU to start (an interpreter, nnsmc, numba's cached kernels,
    mujoco); ``nnsmc reproduce`` would otherwise start two for each of its seven stages (its Monte
    Carlo section is a sweep, whose executor starts its own).
    Each run installs its own MuJoCo callbacks, so a worker runs any job after any other.
    """
    global _shared
    if workers <= 1:
        yield None
        return
    outer = _shared
    with mp.get_context("spawn").Pool(workers) as pool:
        _shared = pool
        try:
            yield pool
        finally:
            _shared = outer


def start_jobs(worker: Callable[[Any], Any], jobs: list, workers: int, chunksize: int = 1) -> Iterator[Any]:
    """``worker(job)`` of every job: started now in the shared pool (:func:`shared_pool`), else, once
    iterated, in ``min(workers, len(jobs))`` spawned processes (each owns its MuJoCo callbacks) or in
    this one (one worker, or one job).  The results come in the order of ``jobs``, whatever order the
    workers finish in, so every sum and bootstrap over them is the same whatever the scheduling."""
    if workers > 1 and _shared is not None:
        return _shared.imap(worker, jobs, chunksize=chunksize)

    def own() -> Iterator[Any]:
        if workers <= 1 or len(jobs) <= 1:
            yield from map(worker, jobs)
            return
        with mp.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            yield from pool.imap(worker, jobs, chunksize=chunksize)

    return own()


def collect(results: Iterator[Any], total: int, progress: bool, desc: str) -> list[Any]:
    """The results of :func:`start_jobs`, with a progress bar."""
    from tqdm import tqdm

    records: list[Any] = []
    with tqdm(total=total, desc=desc, unit="run", disable=not progress, dynamic_ncols=True) as bar:
        for rec in results:
            records.append(rec)
            bar.update()
    return records


def run_jobs(worker: Callable[[Any], dict], jobs: list, workers: int, progress: bool, desc: str,
             chunksize: int = 1) -> list[dict]:
    """``worker(job)`` of every job (:func:`start_jobs`), with a progress bar; the results in the order of ``jobs``."""
    return collect(start_jobs(worker, jobs, workers, chunksize), len(jobs), progress, desc)


def pool_map_async(worker: Callable[[Any], Any], jobs: list, workers: int) -> Callable[[], list[Any]]:
    """:func:`start_jobs` of every job, returned as the function that waits for their results (in the
    order of ``jobs``): a section's runs start now in the shared pool and are collected later."""
    results = start_jobs(worker, jobs, workers)
    return lambda: list(results)


def true_equivalent_control(cfg, data: np.ndarray, columns: tuple[str, ...]) -> np.ndarray:
    """Eq. 8 on the *true* plant with the scenario's accelerations, along a trajectory.

    This is what the equivalent control really was; controllers cannot compute it
    (they only know the nominal plant); the report uses it to judge claim 5.
    """
    from .. import kernels, systems

    surf = Surface.from_params(cfg.controller_params())
    true_p = cfg.true_params()
    sc = cfg.scenario_obj()
    out = np.full(len(data), math.nan)
    kernels.equivalent_along(surf.c1, surf.c2, surf.alpha1, surf.alpha2, float(cfg.run["yd"].value),
                             systems.of(true_p).constants(true_p),
                             sc.d1, sc.d2_amp, sc.d2_omega, sc.d2_phase, sc.fu1_gain, sc.fu2_gain,
                             sc.fu1_gain != 0.0, sc.d2_amp != 0.0, sc.fu2_gain != 0.0,
                             np.ascontiguousarray(data[:, :5], dtype=float), out)
    return out


def reaching_authority(cfg) -> float | None:
    """The switching authority on dS/dt at upright [units of S per s]: ``eta`` of the SMC family and
    IANSMC; ``K |g_S(0)|`` of NNSMC, whose switching term is in newtons (docs/fairness.md §1)."""
    g = cfg.controller_params()
    if "eta" in g:
        return float(g["eta"])
    surf = Surface.from_params(g)
    if "K" in g and surf is not None:
        _, _, gain = surf.equivalent(cfg.nominal_params(), (0.0, 0.0, 0.0, 0.0), 0.0)
        return float(g["K"]) * abs(gain)
    return None


def predicted_offset(cfg, duration: float) -> dict[str, float] | None:
    """The offset the scenario leaves on S = 0 for any controller (:func:`nnsmc.surface.structural_offset`,
    at the target, at rest): its value at the end and its largest magnitude over the second half [m]."""
    surf = Surface.from_params(cfg.controller_params())
    if surf is None:
        return None
    return dict(_offset_along(surf, cfg.true_params(), cfg.scenario_obj(), float(cfg.run["yd"].value), float(duration)))


@functools.lru_cache(maxsize=1024)
def _offset_along(surf: Surface, p: Any, scen: Any, yd: float, duration: float) -> tuple[tuple[str, float], ...]:
    """:func:`predicted_offset` of frozen (hashable) inputs: the controllers of one design and case share it."""
    from ..surface import structural_offset

    times = np.linspace(duration / 2.0, duration, 201)
    e = np.array([structural_offset(surf, p, scen.accel(float(t), yd, 0.0, 0.0, 0.0)) for t in times])
    return (("final", float(e[-1])), ("late_max_abs", float(np.max(np.abs(e)))))


def post_reaching(t: np.ndarray, y_err: np.ndarray, s: np.ndarray | None, phi: float | None) -> dict[str, Any]:
    """The sliding phase of one run and what follows it (issue 13's post-reaching window).

    ``t_reach``: the first time from which ``|S| <= phi`` (the boundary layer) holds to the
    end of the run, or ``None`` when it never does (no S, a diverged or still-reaching run).
    Over ``[t_reach, T]``: the largest and the mean ``|y - yd|`` [m] and the final one.
    """
    none = {"t_reach": None, "y_err_post_max": None, "y_err_post_mean": None}
    if s is None or phi is None or not len(t) or not np.all(np.isfinite(s)):
        return none
    outside = np.flatnonzero(np.abs(s) > phi)
    k = 0 if not len(outside) else int(outside[-1]) + 1
    if k >= len(t) - 1:  # it entered at the last row, or never
        return none
    e = np.abs(y_err[k:])
    return {"t_reach": float(t[k]), "y_err_post_max": float(np.max(e)), "y_err_post_mean": float(np.mean(e))}


def _rel_rms(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float | None:
    ok = mask & np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return None
    den = float(np.sqrt(np.mean(b[ok] ** 2)))
    return float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2)) / den) if den > 0 else None


def execute(spec: RunSpec, out_dir: str | None = None, duration: float = 20.0, seed: int = 0) -> dict[str, Any]:
    """Run one entry; write its files under ``out_dir/runs/<run_id>`` and return its record."""
    from ..outputs import write_run

    cfg = resolve(plant=spec.plant, controller=spec.controller, scenario=spec.scenario, design=spec.design,
                  run_values={"mass_scale": spec.mass_scale, "duration": duration, "seed": seed}, sets=dict(spec.sets))
    result = run(cfg)
    record: dict[str, Any] = {**asdict(spec), "run_id": spec.run_id, "metrics": result.metrics}
    record["sets"] = dict(spec.sets)
    record["params"] = {k: v.as_json() for k, v in cfg.gains.items()}
    record["authority"] = reaching_authority(cfg)
    record["structural_offset"] = predicted_offset(cfg, duration)
    s_col = result.column("S") if "S" in result.columns else None
    phi = cfg.controller_params().get("phi")
    record["post"] = post_reaching(result.t, result.data[:, 1] - cfg.run["yd"].value, s_col,
                                   None if result.diverged or phi is None else float(phi))
    if "ueq_nn" in result.columns:
        ueq_true = true_equivalent_control(cfg, result.data, result.columns)
        t_reach = record["post"]["t_reach"]
        mask = result.t >= (t_reach if t_reach is not None else math.inf)  # the sliding phase only
        record["ueq_nn_rel_err"] = _rel_rms(result.column("ueq_nn"), ueq_true, mask)
        record["ueq_nominal_rel_err"] = _rel_rms(result.column("ueq"), ueq_true, mask)
        # what the model-target variant learns: the nominal model's ueq
        record["ueq_nn_vs_model_rel_err"] = _rel_rms(result.column("ueq_nn"), result.column("ueq"), mask)
        extra = {"ueq_true": ueq_true}
    else:
        extra = {}
    if out_dir is not None:
        d = Path(out_dir) / "runs" / spec.run_id
        d.mkdir(parents=True, exist_ok=True)
        write_run(d, result)
    record["_columns"] = result.columns
    record["_data"] = result.data
    record["_extra"] = extra
    return record
