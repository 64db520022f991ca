#!/usr/bin/env python
"""Per-step cost of nnsmc's closed loop against MuJoCo's own RK4 step.

Measures, in one process on one machine, with the repetitions interleaved
(each round runs ``a, b1, a, b2, ...``: every case right after its own bare
run), the wall time per step of:

  (a) a bare Python loop ``for _ in range(n): mujoco.mj_step(model, data)`` on
      the model nnsmc compiles (``build_model(CartPoleParams())``: RK4, 1 ms);
  (b) ``nnsmc.runner.simulate`` on :class:`MujocoPlant` with the ``none`` and
      ``sine`` controllers (scenario none);
  (c) the same with ``smc-sat`` (a model-based controller), for information;
  (d) the analytic plant with ``none`` and ``smc-sat``, for information.

Each case is timed over the whole call (for ``simulate``: reset, loop, the
conversion of the rows to an array and the metrics), divided by the number of
steps.  Plants and controllers are built once, outside the timing.  The table
reports the median µs/step over the rounds and the median and range over
rounds of each case's ratio to the bare run just before it.
The goals (issue 12, paired ratios): the MuJoCo plant with ``none`` at most
1.10 and with ``smc-sat`` at most 1.20 times MuJoCo's own step, and the analytic
plant with ``smc-sat`` at most 0.5 times it.

    python benchmarks/bench_step.py                 # print the table
    python benchmarks/bench_step.py --write         # and update BENCHMARKS.md

The garbage collector is left on (real runs have it); no BLAS call is on the
hot path, so OPENBLAS_* settings do not matter here (they are reported).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import re
import statistics
import sys
import time
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from nnsmc.config import resolve
from nnsmc.model import CartPoleParams
from nnsmc.params import X0_DEFAULT
from nnsmc.plants.analytic import AnalyticPlant
from nnsmc.plants.mujoco_plant import MujocoPlant, build_model
from nnsmc.runner import make_controller, simulate
from nnsmc.scenarios import scenario

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS_MD = ROOT / "BENCHMARKS.md"
START, END = "<!-- bench_step:start -->", "<!-- bench_step:end -->"
GOALS = {"mujoco-none": 1.10, "mujoco-smc-sat": 1.20, "analytic-smc-sat": 0.50}  # issue 12, x bare mj_step
DT = 0.001
YD = 2.0

HEADER = """# Benchmarks

Timing scripts live in `benchmarks/`; each one rewrites its own section of this
file (between its `<!-- NAME:start -->` and `<!-- NAME:end -->` markers) and
leaves the others alone.  Run them from the repository root with the project's
venv (`source .venv/bin/activate`, or `scripts/bootstrap.sh` first):

- `python benchmarks/bench_step.py [--steps N] [--reps R] [--write]`: per-step
  cost of the closed loop (`nnsmc.runner.simulate`) against a bare
  `mujoco.mj_step` loop on the same model.

Numbers depend on the machine and on what else runs on it; compare ratios
measured in the same run, not absolute times across runs.
"""


from _common import cpu_model


def make_cases(n_steps: int) -> list[tuple[str, str, Callable[[], None]]]:
    """(key, label, run) for every case; ``run`` does ``n_steps`` steps."""
    x0 = tuple(X0_DEFAULT)
    params = CartPoleParams()
    none = scenario("none")

    # (a) the bare loop on the model nnsmc compiles.
    model = build_model(params, DT, YD)
    data = mujoco.MjData(model)

    def bare() -> None:
        mujoco.mj_resetData(model, data)
        data.qpos[0], data.qpos[1] = x0[0], x0[2]
        data.qvel[0], data.qvel[1] = x0[1], x0[3]
        mujoco.mj_forward(model, data)
        for _ in range(n_steps):  # the loop of the issue, as written there
            mujoco.mj_step(model, data)

    cases: list[tuple[str, str, Callable[[], None]]] = [
        ("bare", "(a) bare `mj_step` loop, same model", bare),
    ]

    def closed_loop(plant_name: str, ctrl: str) -> Callable[[], None]:
        cfg = resolve(plant=plant_name, controller=ctrl, scenario="none")
        if cfg.run["dt"].value != DT or cfg.run["yd"].value != YD:
            raise RuntimeError("nnsmc's default dt or yd changed: update the benchmark")
        controller = make_controller(cfg)
        if plant_name == "mujoco":
            plant = MujocoPlant(params, none, DT, yd=YD)
            m = plant.model
            same = (m.opt.integrator == model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
                    and m.opt.timestep == model.opt.timestep == DT
                    and np.array_equal(m.body_mass, model.body_mass)
                    and np.array_equal(m.body_inertia, model.body_inertia))
            if not same:
                raise RuntimeError("MujocoPlant's model differs from build_model(CartPoleParams())")
        else:
            plant = AnalyticPlant(params, none, DT)
        lim = cfg.run["theta_limit"].value

        def run() -> None:
            res = simulate(plant, controller, x0, n_steps, dt=DT, yd=YD, theta_limit=lim)
            if res.reason is not None or len(res.data) != n_steps + 1:
                raise RuntimeError(f"{plant_name}/{ctrl} failed during the benchmark: {res.reason}")

        return run

    cases += [
        ("mujoco-none", "(b) `simulate`, MuJoCo plant, `none`", closed_loop("mujoco", "none")),
        ("mujoco-sine", "(b) `simulate`, MuJoCo plant, `sine`", closed_loop("mujoco", "sine")),
        ("mujoco-smc-sat", "(c) `simulate`, MuJoCo plant, `smc-sat`", closed_loop("mujoco", "smc-sat")),
        ("analytic-none", "(d) `simulate`, analytic plant, `none`", closed_loop("analytic", "none")),
        ("analytic-smc-sat", "(d) `simulate`, analytic plant, `smc-sat`", closed_loop("analytic", "smc-sat")),
    ]
    return cases


def measure(n_steps: int, reps: int) -> tuple[list[tuple[str, str]], dict[str, list[float]], dict[str, list[float]]]:
    """µs/step of every case in every round, and each case's ratio to the bare loop run just before it.

    A round runs ``bare, case1, bare, case2, ...``: every case is paired with a
    bare run adjacent in time, so a slow spell of the machine (another process,
    the hypervisor) hits both sides of a ratio alike.
    """
    cases = make_cases(n_steps)
    for _, _, run in cases:  # warm-up: imports, caches, first-call costs
        run()
    (bare_key, _, bare), others = cases[0], cases[1:]
    times: dict[str, list[float]] = {key: [] for key, _, _ in cases}
    ratios: dict[str, list[float]] = {key: [] for key, _, _ in cases}
    clock = time.perf_counter
    for _ in range(reps):
        for key, _, run in others:
            t0 = clock()
            bare()
            t1 = clock()
            run()
            t2 = clock()
            b, c = (t1 - t0) / n_steps * 1e6, (t2 - t1) / n_steps * 1e6
            times[bare_key].append(b)
            times[key].append(c)
            ratios[bare_key].append(1.0)
            ratios[key].append(c / b)
    return [(key, label) for key, label, _ in cases], times, ratios


def table(labels: list[tuple[str, str]], times: dict[str, list[float]],
          ratios: dict[str, list[float]]) -> tuple[str, dict[str, float]]:
    med = {key: statistics.median(ratios[key]) for key, _ in labels}
    lines = [
        "| case | µs/step, median | min – max | × bare `mj_step` (median of paired ratios) | paired ratios, min – max |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for key, label in labels:
        ts, rs = times[key], ratios[key]
        lines.append(f"| {label} | {statistics.median(ts):.2f} | {min(ts):.2f} – {max(ts):.2f} "
                     f"| {med[key]:.3f} | {min(rs):.3f} – {max(rs):.3f} |")
    return "\n".join(lines), med


def environment() -> str:
    blas = ", ".join(f"{k}={os.environ[k]}" for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE") if k in os.environ)
    return (f"CPU {cpu_model()} ({os.cpu_count()} logical cores); Python {platform.python_version()}, "
            f"mujoco {mujoco.__version__}, numpy {np.__version__}; "
            f"{blas or 'OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE unset'}")


def section(body: str, ratios: dict[str, float], n_steps: int, reps: int, load: tuple[float, float]) -> str:
    verdicts = ", ".join(f"`{k}` × {ratios[k]:.3f} (goal ≤ {g:.2f}: {'met' if ratios[k] <= g else 'missed'})"
                         for k, g in GOALS.items())
    today = _dt.datetime.now(_dt.timezone.utc).date().isoformat()
    return "\n".join([
        START,
        "## Per-step cost of the closed loop (`benchmarks/bench_step.py`)",
        "",
        f"Measured {today}; {environment()}.",
        "",
        f"Run: `python benchmarks/bench_step.py [--steps N] [--reps R] [--write]` (this run: "
        f"`--steps {n_steps} --reps {reps}`).",
        "",
        f"{reps} rounds; a round runs each case once, {n_steps} steps, right after its own run of (a) "
        f"(a, b, a, b, ...). RK4, dt = {DT * 1e3:g} ms, scenario none, x0 = {tuple(X0_DEFAULT)}. `simulate` is "
        "timed over the whole call (reset, loop, rows to array, metrics); plants and controllers are built "
        "beforehand. Paired ratio: a case's time over the (a) run just before it; the table gives its median "
        "over the rounds (the goal is judged on it) and its range. "
        f"1-min load average {load[0]:.2f} before, {load[1]:.2f} after (2 cores: above ~0.5 means another "
        "process shared the machine, and the spread grows).",
        "",
        body,
        "",
        f"Goals (issue 12, paired ratios to MuJoCo's own RK4 step): {verdicts}.",
        END,
    ])


def write(sec: str, path: Path) -> None:
    text = path.read_text() if path.is_file() else HEADER
    pattern = re.compile(re.escape(START) + r".*?" + re.escape(END), re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _: sec, text, count=1)
    else:
        text = text.rstrip("\n") + "\n\n" + sec + "\n"
    path.write_text(text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20_000, help="steps per repetition (default 20000)")
    ap.add_argument("--reps", type=int, default=7, help="interleaved rounds (default 7)")
    ap.add_argument("--write", action="store_true", help=f"replace the bench_step section of {BENCHMARKS_MD.name}")
    ap.add_argument("--file", type=Path, default=BENCHMARKS_MD, help="Markdown file for --write")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.reps < 1:
        ap.error("--steps and --reps must be >= 1")
    load0 = os.getloadavg()[0]
    labels, times, paired = measure(args.steps, args.reps)
    body, ratios = table(labels, times, paired)
    sec = section(body, ratios, args.steps, args.reps, (load0, os.getloadavg()[0]))
    print(sec)
    if args.write:
        write(sec, args.file)
        print(f"\nwrote {args.file}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
