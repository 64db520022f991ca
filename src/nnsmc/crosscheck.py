"""Analytic model against the MuJoCo twin, measured.

Three kinds of evidence:

* trajectories: the same open-loop (and, once controllers exist, closed-loop)
  cases on both plants, largest |Δy| and |Δθ|;
* the mass matrix and the accelerations ``qacc`` of the compiled MJCF against
  eq. 1 at random states and forces (relative error);
* integrators: MuJoCo with Euler, and the analytic model with Euler, against RK4.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from . import systems
from .config import resolve
from .plant_compare import trajectory_differences
from .runner import run


@dataclass(frozen=True)
class Case:
    """One cross-check case: a controller, a scenario and its parameters."""

    name: str
    controller: str
    scenario: str = "none"
    duration: float = 5.0
    sets: tuple[tuple[str, Any], ...] = ()
    mass_scale: float = 1.0


OPEN_LOOP_CASES = (
    Case("free fall", "none"),
    Case("sine 5 N, 2 rad/s", "sine", sets=(("amplitude", 5.0), ("omega", 2.0))),
    Case("sine, matched", "sine", "matched", sets=(("amplitude", 5.0), ("omega", 2.0))),
    Case("sine, unmatched", "sine", "unmatched", sets=(("amplitude", 5.0), ("omega", 2.0))),
    Case("free fall, unmatched, mass x1.2", "none", "unmatched", mass_scale=1.2),
)


def open_loop_cases(system: str = systems.DEFAULT) -> tuple[Case, ...]:
    """:data:`OPEN_LOOP_CASES` for ``system``: the sine scaled (:attr:`nnsmc.systems.System.sine_amplitude`),
    and every case started from the cart-pendulum's tilt ``x0 = (0, 0, 0.1, 0)`` (the crane's default start hangs still)."""
    s = systems.get(system)
    a = s.sine_amplitude
    start = () if s.x0 == ((0.0, 0.0, 0.1, 0.0), "paper") else (("x0", "0,0,0.1,0"),)  # the paper's start
    return tuple(Case(c.name.replace("5 N", f"{a:g} {s.input[1]}"), c.controller, c.scenario, c.duration,
                      tuple((k, a if k == "amplitude" else v) for k, v in c.sets) + start, c.mass_scale)
                 for c in OPEN_LOOP_CASES)


def _cfg(case: Case, plant: str, extra_sets: dict[str, Any] | None = None, system: str = systems.DEFAULT):
    return resolve(system=system, plant=plant, controller=case.controller, scenario=case.scenario,
                   run_values={"duration": case.duration, "mass_scale": case.mass_scale},
                   sets={**dict(case.sets), **(extra_sets or {})})


def compare_case(case: Case, mujoco_integrator: str = "rk4", analytic_integrator: str = "rk4",
                 extra_sets: dict[str, Any] | None = None, system: str = systems.DEFAULT) -> dict[str, Any]:
    """Run ``case`` on both plants of ``system``; largest differences in x1 and x3 over the run."""
    out = {}
    results = {}
    for plant, integ in (("analytic", analytic_integrator), ("mujoco", mujoco_integrator)):
        results[plant] = run(_cfg(case, plant, extra_sets, system), integrator=integ)
    a, m = results["analytic"], results["mujoco"]
    diff = trajectory_differences(a.data, m.data)  # the one comparison, also nnsmc compare's
    out["case"] = case.name
    out["controller"] = case.controller
    out["scenario"] = case.scenario
    out["mass_scale"] = case.mass_scale
    out["duration"] = case.duration
    out["integrators"] = {"analytic": analytic_integrator, "mujoco": mujoco_integrator}
    for key in ("max_abs_dy", "max_abs_dtheta", "max_abs_du", "rows_compared"):
        out[key] = diff[key]
    out["diverged"] = {"analytic": a.diverged, "mujoco": m.diverged}
    out["theta_range"] = [float(np.min(a.x[:, 2])), float(np.max(a.x[:, 2]))]
    out["rows"] = diff["rows"]
    return out


def random_states(n: int, seed: int) -> np.ndarray:
    """``n`` states (y, ẏ, θ, θ̇) and forces: columns y, ẏ, θ, θ̇, u."""
    rng = np.random.default_rng(seed)
    lo = np.array([-5.0, -5.0, -np.pi, -10.0, -50.0])
    hi = -lo
    return rng.uniform(lo, hi, size=(n, 5))


def dynamics_check(params: Any, n: int = 100, seed: int = 0) -> dict[str, Any]:
    """Mass matrix and ``qacc`` of the compiled MJCF against the analytic model at ``n`` random states.

    Returns the largest relative errors: element-wise ``|a - b| / |b|`` for the mass
    matrix, and ``|qacc - (f + b u)| / (|f| + |b u|)`` for the accelerations.
    """
    import mujoco

    from .plants.mujoco_model import build_model, full_mass_matrix

    system = systems.of(params)
    qa, qp = system.qpos  # the twin's addresses of x1 and x3
    order = [qa, qp]
    model = build_model(params)
    data = mujoco.MjData(model)
    worst_m = 0.0
    worst_a = 0.0
    for y, yd, th, thd, u in random_states(n, seed):
        data.qpos[qa], data.qpos[qp] = y, th
        data.qvel[qa], data.qvel[qp] = yd, thd
        data.ctrl[0] = u
        mujoco.mj_forward(model, data)
        mm = full_mass_matrix(model, data)[np.ix_(order, order)]
        ref = system.mass_matrix(params, (y, yd, th, thd))
        worst_m = max(worst_m, float(np.max(np.abs(mm - ref) / np.maximum(np.abs(ref), 1e-12))))
        f1, f2, b1, b2 = system.terms(params, (y, yd, th, thd))
        acc = np.array([f1 + b1 * u, f2 + b2 * u])
        qacc = np.array([data.qacc[qa], data.qacc[qp]])
        # Relative to the size of the terms: f + b u can nearly cancel, and then |acc| says nothing.
        scale = np.maximum(np.abs([f1, f2]) + np.abs([b1 * u, b2 * u]), 1e-12)
        worst_a = max(worst_a, float(np.max(np.abs(qacc - acc) / scale)))
    return {"n_states": n, "seed": seed, "mass_matrix_max_rel_err": worst_m, "qacc_max_rel_err": worst_a}


def crosscheck(cases: Iterable[Case] | None = None, closed_loop: Iterable[Case] = (), seed: int = 0,
               progress=None, system: str = systems.DEFAULT) -> dict[str, Any]:
    """Every piece of evidence for ``system`` in one dictionary (written as ``crosscheck.json``);
    ``cases`` default to :func:`open_loop_cases` of the system."""
    cases = list(open_loop_cases(system) if cases is None else cases)
    closed = list(closed_loop)
    report: dict[str, Any] = {"system": system,
                              "tolerance": {"max_abs_dy": 1e-6, "max_abs_dtheta": 1e-6, "relative_dynamics": 1e-9}}
    report["trajectories"] = []
    for case in cases + closed:
        report["trajectories"].append(compare_case(case, system=system))
        if progress:
            progress(case.name)
    report["integrators"] = []
    for case in cases[:2]:
        report["integrators"].append(compare_case(case, mujoco_integrator="euler", system=system))
        report["integrators"].append(compare_case(case, analytic_integrator="euler", mujoco_integrator="rk4",
                                                  system=system))
        if progress:
            progress(case.name + " (Euler)")
    sysm = systems.get(system)
    base = sysm.nominal()
    report["dynamics"] = {sysm.nominal_name: dynamics_check(base, seed=seed),
                          "mass x1.2": dynamics_check(base.scaled(1.2), seed=seed + 1)}
    for k, (name, values) in enumerate(sysm.check_params.items()):
        report["dynamics"][name] = dynamics_check(sysm.nominal(**values), seed=seed + 2 + k)
    for r in report["trajectories"]:
        # every row compared (a NaN row is skipped by the differences, so it must fail here), the same outcome
        whole = r["rows_compared"] == r["rows"]["analytic"] == r["rows"]["mujoco"]
        same = r["diverged"]["analytic"] == r["diverged"]["mujoco"]
        r["within_tolerance"] = bool(whole and same and r["max_abs_dy"] <= 1e-6 and r["max_abs_dtheta"] <= 1e-6)
    report["closed_loop"] = [r["case"] for r in report["trajectories"][len(cases):]]
    # the open-loop cases judge the twin; a closed loop also measures how the controller amplifies a difference
    ok_traj = all(r["within_tolerance"] for r in report["trajectories"][: len(cases)])
    ok_dyn = all(d["mass_matrix_max_rel_err"] <= 1e-9 and d["qacc_max_rel_err"] <= 1e-9 for d in report["dynamics"].values())
    report["passed"] = bool(ok_traj and ok_dyn)
    return report


def _e(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2e}"


def markdown(report: dict[str, Any]) -> str:
    """The cross-check as Markdown tables (GFM, cells escaped by :func:`nnsmc.report.markdown.table`)."""
    from .report.markdown import table

    sysm = systems.get(report.get("system", systems.DEFAULT))
    (x1, u1), _, (x3, u3), _ = sysm.coordinates
    what = "" if sysm.name == systems.DEFAULT else f" ({sysm.name})"
    lines = [f"# Analytic model vs MuJoCo twin{what}", "",
             "Largest differences over each run (dt = 1 ms; row k compared at the same t_k).", ""]
    closed = set(report.get("closed_loop", ()))
    rows = []
    for r in report["trajectories"] + report["integrators"]:
        integ = f"{r['integrators']['analytic']} / {r['integrators']['mujoco']}"
        kind = " (closed loop)" if r["case"] in closed else ""
        within = "" if "within_tolerance" not in r else "yes" if r["within_tolerance"] else "**no**"
        rows.append([f"{r['case']}{kind}", r["controller"], r["scenario"], f"x{r['mass_scale']:g}", integ,
                     *(_e(r[k]) for k in ("max_abs_dy", "max_abs_dtheta", "max_abs_du")), within])
    lines += table(("case", "controller", "scenario", "mass", "integrators (analytic / MuJoCo)", f"max abs d{x1} [{u1}]",
                    f"max abs d{x3} [{u3}]", f"max abs du [{sysm.input[1]}]", "within 1e-6"), rows)
    lines += ["", "Mass matrix and qacc of the compiled MJCF against the analytic model (eq. 1 for the "
              "cart-pendulum) at random states (relative error):", ""]
    lines += table(("parameters", "states", "mass matrix", "qacc"),
                   ([name, d["n_states"], f"{d['mass_matrix_max_rel_err']:.2e}", f"{d['qacc_max_rel_err']:.2e}"]
                    for name, d in report["dynamics"].items()))
    lines += ["", f"Within tolerance (1e-6 on the open-loop RK4 trajectories, 1e-9 on dynamics): "
              f"**{'yes' if report['passed'] else 'NO'}**", ""]
    if closed:
        lines += ["Closed-loop cases are reported, not judged: a controller can amplify the plants' round-off "
                  "difference (a sign(S) law most of all).", ""]
    return "\n".join(lines)
