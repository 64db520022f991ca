"""Sweep throughput and memory (issues 5 and 12), written to BENCHMARKS.md between its bench_sweep markers.

For smc-sat, iansmc and nnsmc, measured side by side, in interleaved rounds:

* **MuJoCo ceiling**: ``mujoco.rollout`` replaying open-loop steps (zero force)
  of the very models a 256-trial sweep compiles (one per sampled plant, RK4,
  1 ms), from the same initial states, for 10 s, on 2 threads; and the
  **same-physics ceiling**, the same rollout with the disturbance parameters in
  its data, so that MuJoCo also runs the disturbance callback the sweep runs;
* **MuJoCo sweep**: ``run_sweep`` of those 256 trials x 10 s (the default
  robustness randomisation on the MuJoCo plant, all of the paper's
  disturbances) on the same 2 threads (16 groups of 16 trials, each stepped in
  compiled stretches, shared by the threads); the whole sweep is timed (spec, 256 model compilations,
  stepping, controllers, part and results files); goal >= 0.9 x the same-physics
  ceiling, the ceilings measured just before and just after it (their mean);
* **analytic sweep**: ``run_sweep`` of 8192 trials x 10 s on 2 worker processes
  (4 chunks of 2048), timed whole (process start included); goal >= 25 x the MuJoCo
  ceiling for smc-sat and iansmc;
* **memory**: a 10 000-trial sweep in a fresh process (``nnsmc sweep``, 2
  workers); peak resident set of the parent and of the largest worker
  (``getrusage``); goal <= 1 GiB in every process.

Usage: ``python benchmarks/bench_sweep.py [--rounds 5] [--no-write]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ("smc-sat", "iansmc", "nnsmc")
START, END = "<!-- bench_sweep:start -->", "<!-- bench_sweep:end -->"


from _common import cpu_model as cpu_name


def numba_version() -> str:
    import numba

    return numba.__version__


def mujoco_spec(controller: str, n: int = 256, duration: float = 10.0):
    from nnsmc.sweep.robustness import spec_path
    from nnsmc.sweep.spec import load_spec

    return load_spec(spec_path(), controllers=[controller], plant="mujoco", n=n, chunk=n, sets=[f"duration={duration}"])


def analytic_spec(controller: str, n: int = 8192, duration: float = 10.0):
    from nnsmc.sweep.robustness import spec_path
    from nnsmc.sweep.spec import load_spec

    return load_spec(spec_path(), controllers=[controller], n=n, chunk=2048, sets=[f"duration={duration}"])


def rollout_ceiling(spec, nthread: int = 2, block: int = 2000, disturbed: bool = False) -> float:
    """Trial-steps/s of mujoco.rollout on the sweep's own models and initial states.

    ``disturbed``: the rollout's data carry a trial's disturbance parameters, so MuJoCo
    steps the same physics as the sweep, the disturbance callback's four evaluations a
    step included (the parameters' values do not change the cost).
    """
    import mujoco
    from mujoco import rollout

    from nnsmc.plants.mujoco_disturbance import N_USERDATA, userdata
    from nnsmc.sweep.mujoco_batch import BatchMujocoPlant

    trials = [spec.trial(i) for i in range(spec.n)]
    plant = BatchMujocoPlant([t.params for t in trials], [t.scenario for t in trials],
                             np.array([t.x0 for t in trials]), spec.run["dt"])
    models = plant.models
    datas = [mujoco.MjData(models[0]) for _ in range(nthread)]
    if disturbed:
        for d in datas:
            d.userdata[:N_USERDATA] = userdata(trials[0].scenario, trials[0].params.L)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    size = mujoco.mj_stateSize(models[0], kind)
    state0 = np.zeros((spec.n, size))
    for i, (m, t) in enumerate(zip(models, trials)):
        d = mujoco.MjData(m)
        d.qpos[:] = (t.x0[0], t.x0[2])
        d.qvel[:] = (t.x0[1], t.x0[3])
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, state0[i], kind)
    steps = spec.n_steps
    out = np.empty((spec.n, block, size))
    ctrl = np.zeros((spec.n, block, 1))
    init = state0
    t0 = time.perf_counter()
    done = 0
    while done < steps:
        k = min(block, steps - done)
        rollout.rollout(models, datas, init, ctrl[:, :k], nstep=k, state=out[:, :k], skip_checks=True)
        init = out[:, k - 1].copy()
        done += k
    return spec.n * steps / (time.perf_counter() - t0)


def cpu_split(spec, controller: str, steps: int = 1000) -> tuple[float, float]:
    """CPU time per step [s] of all trials on one thread: (the closed loop's own work, MuJoCo's mj_step calls).

    The trials are split into the engine's groups (``GROUP_SIZE`` trials); the
    closed loop of each group is timed whole (compiled stretches of steps, law,
    metrics, disturbances, checks and MuJoCo), then MuJoCo's part alone
    (``step_all``: ``mj_setState``, ``mj_step``, ``mj_getState`` of each trial,
    zero force); the difference is the loop's own work.  CPU time is disturbed by
    other processes far less than the wall-clock ratios.
    """
    from nnsmc.sweep.batch_controllers import make_batch_controller
    from nnsmc.sweep.engine import make_batch_plant, simulate_batch
    from nnsmc.kernels import step_all
    from nnsmc.sweep.engine import GROUP_SIZE
    from nnsmc.metrics import late_start_row

    trials = [spec.trial(i) for i in range(spec.n)]
    groups = np.array_split(np.arange(spec.n), -(-spec.n // GROUP_SIZE))
    dt = spec.run["dt"]
    total = mj = 0.0
    for g in groups:  # each group's loop, then its MuJoCo part alone, back to back
        plant = make_batch_plant(spec, [trials[i] for i in g])
        ctrl = make_batch_controller(spec.configs[controller], len(g))
        t0 = time.process_time()
        simulate_batch(plant, ctrl, steps, dt=dt, yd=spec.run["yd"], theta_limit=spec.run["theta_limit"],
                       late_start=np.full(len(g), late_start_row(steps + 1, dt)))
        total += time.process_time() - t0
        p = make_batch_plant(spec, [trials[i] for i in g])
        t0 = time.process_time()
        for _ in range(steps):
            step_all(p._fns, p.mp, p.dp, p.ids, p.all, len(p.ids), p.cq, p.st, p.spec_in, p.spec_out)
        mj += time.process_time() - t0
    return (total - mj) / steps, mj / steps


def sweep_rate(spec, workers: int, nthread: int | None = None) -> float:
    """Trial-steps/s of a whole run_sweep (timed from the call to its return)."""
    from nnsmc.sweep.executors import run_sweep

    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        t0 = time.perf_counter()
        run_sweep(spec, Path(tmp) / "out", workers=workers, progress=False, nthread=nthread)
        el = time.perf_counter() - t0
    return spec.n * spec.n_steps / el


MEMORY_CODE = r"""
import os, sys, threading, time
import nnsmc.cli

def hwm(pid):
    # VmHWM: the process's own peak RSS (getrusage would also count what a fork inherited)
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None

peaks, stop = {}, threading.Event()

def children(pid):
    out = []
    try:
        for tid in os.listdir(f"/proc/{pid}/task"):
            out += [int(c) for c in open(f"/proc/{pid}/task/{tid}/children").read().split()]
    except OSError:
        pass
    return out

def watch():
    while not stop.is_set():
        for c in children(os.getpid()):
            v = hwm(c)
            if v is not None:
                peaks[c] = max(peaks.get(c, 0.0), v)
        time.sleep(0.1)

th = threading.Thread(target=watch, daemon=True)
th.start()
t0 = time.perf_counter()
rc = nnsmc.cli.main(sys.argv[1:])
el = time.perf_counter() - t0
stop.set(); th.join()
print("RSS", hwm(os.getpid()), max(peaks.values(), default=0.0), el, rc, len(peaks))
"""


def memory(plant: str, controller: str, n: int, duration: float) -> dict[str, float]:
    """Peak RSS [MiB] (VmHWM) of a fresh ``nnsmc sweep`` process and of its largest worker."""
    with tempfile.TemporaryDirectory(prefix="bench_sweep_mem_") as tmp:
        args = ["sweep", "--spec", str(ROOT / "src/nnsmc/sweep/specs/robustness.toml"), "--controller", controller,
                "--plant", plant, "--n", str(n), "--set", f"duration={duration}",
                "--set", f"chunk={1024 if plant == 'analytic' else 256}", "--workers", "2", "--no-progress",
                "--out", tmp + "/out"]
        env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
        res = subprocess.run([sys.executable, "-c", MEMORY_CODE, *args], capture_output=True, text=True, env=env,
                             timeout=3600)
        line = [ln for ln in res.stdout.splitlines() if ln.startswith("RSS")]
        if res.returncode != 0 or not line:
            raise RuntimeError(f"memory run failed: {res.stderr[-2000:]}")
        _, s, c, el, rc, _n = line[0].split()
        return {"parent": float(s), "worker": float(c), "seconds": float(el)}


def draw_seconds(controller: str) -> float:
    """Seconds to draw and build one analytic trial of the workload (``SweepSpec.trial``: its
    random parameters, true plant, scenario and start), the median over 3 passes of 2048 trials."""
    spec = analytic_spec(controller)
    spec.trial(0)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        for i in range(2048):
            spec.trial(i)
        times.append((time.perf_counter() - t0) / 2048)
    return float(np.median(times))


WORKER_CODE = """
import sys
from nnsmc.sweep.engine import run_chunk
from nnsmc.sweep.spec import load_spec
from nnsmc.sweep.robustness import spec_path
run_chunk(load_spec(spec_path(), controllers=[sys.argv[1]], n=1, sets=["duration=0.001"]), sys.argv[1], 0)
"""


def worker_start_seconds(controller: str) -> float:
    """Wall seconds of a fresh process that imports the engine, builds a spec and runs one step of one
    trial: what a sweep's worker pays before its first chunk (median of 3)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", WORKER_CODE, controller], check=True, env=env, timeout=600)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--no-write", action="store_true", help="print the section only")
    args = ap.parse_args()
    import mujoco

    load0 = os.getloadavg()[0]
    rows: dict[str, dict[str, list[float]]] = {c: {"ceiling": [], "ceiling_a": [], "ceiling_d": [], "mujoco": [],
                                                   "analytic": [],
                                                   "py": [], "mj": []}
                                               for c in CONTROLLERS}
    for r in range(args.rounds):
        for c in CONTROLLERS:
            ms, an = mujoco_spec(c), analytic_spec(c)
            # each sweep is bracketed by two ceilings (their mean is its reference): the speed of
            # this shared machine drifts by tens of per cent within minutes
            c0, d0 = rollout_ceiling(ms), rollout_ceiling(ms, disturbed=True)
            mj = sweep_rate(ms, workers=2)  # one chunk: runs here, on 2 threads
            d1, c1 = rollout_ceiling(ms, disturbed=True), rollout_ceiling(ms)
            a = sweep_rate(an, workers=2)
            c2 = rollout_ceiling(ms)
            ceil, ceil_a, ceil_d = 0.5 * (c0 + c1), 0.5 * (c1 + c2), 0.5 * (d0 + d1)
            rows[c]["ceiling"].append(ceil)
            rows[c]["ceiling_d"].append(ceil_d)
            rows[c]["ceiling_a"].append(ceil_a)
            rows[c]["mujoco"].append(mj)
            rows[c]["analytic"].append(a)
            py, mjc = cpu_split(ms, c)
            rows[c]["py"].append(py)
            rows[c]["mj"].append(mjc)
            print(f"round {r + 1} {c}: ceiling {ceil:.4g} (same physics {ceil_d:.4g}), mujoco sweep {mj:.4g} "
                  f"({mj / ceil:.3f}x; {mj / ceil_d:.3f}x the same physics), "
                  f"analytic sweep {a:.4g} ({a / ceil_a:.1f}x) trial-steps/s", flush=True)
    draw = draw_seconds("iansmc")
    start = worker_start_seconds("iansmc")
    print(f"fixed costs: a trial's draw {draw * 1e3:.3f} ms, a worker's start {start:.2f} s", flush=True)
    mem = {"analytic": memory("analytic", "nnsmc", 10_000, 5.0), "mujoco": memory("mujoco", "smc-sat", 10_000, 0.2)}
    print(f"memory: {mem}", flush=True)
    load1 = os.getloadavg()[0]

    def med(v):
        return float(np.median(v))

    steps_per_trial = analytic_spec("iansmc").n_steps
    per_worker = med(rows["iansmc"]["analytic"]) / 2  # trial-steps/s of one of the 2 workers
    draw_share = 100.0 * draw / (draw + steps_per_trial / per_worker)
    lines = [START, "## Monte Carlo sweeps (`benchmarks/bench_sweep.py`)", "",
             f"{time.strftime('%Y-%m-%d')}, {cpu_name()}, {os.cpu_count()} cores, 1-minute load average "
             f"{load0:.2f} before and {load1:.2f} after; mujoco {mujoco.__version__}, numpy {np.__version__}, "
             f"Python {platform.python_version()}, numba {numba_version()}.  {args.rounds} interleaved rounds (ceiling, MuJoCo "
             "sweep, ceiling, analytic sweep, ceiling, per controller); each ratio is the median over rounds of the "
             "ratio within a round, against the mean of the two ceilings measured just before and just after that "
             "sweep (the table's ceiling column: those around the MuJoCo sweep).", "",
             "Workload: the default robustness randomisation (masses ±20 %, length ±10 %, θ0 ±0.3 rad, all of the "
             "paper's disturbances with a random d2 phase), RK4 at 1 ms, 10 s per trial.  **Ceiling**: "
             "`mujoco.rollout` replaying open-loop steps of the same 256 models (one per sampled plant) from the same "
             "initial states on 2 threads.  **MuJoCo sweep**: `nnsmc sweep --plant mujoco` of those 256 trials "
             "(one chunk: 16 groups of 16 trials, their closed loops run in compiled stretches that call MuJoCo's "
             "`mj_step`, the groups shared by 2 threads), timed whole: spec, "
             "model compilation, stepping, controllers, disturbances, files.  **Analytic sweep**: 8192 trials on 2 worker processes (4 chunks of 2048), timed "
             "whole including process start.  Peak memory is each process's own VmHWM.", "",
             "The MuJoCo sweep evaluates the scenario's disturbances inside MuJoCo's step, at every RK4 stage "
             "(one compiled `mjcb_passive`, docs/sweeps.md §6), as `nnsmc run` does.  So there are two ceilings: "
             "the rollout of the bare models (**ceiling**, zero disturbance), and the rollout of the same physics "
             "(**same-physics ceiling**: the rollout's data carry a trial's disturbance parameters, so MuJoCo "
             "pays the callback's four evaluations a step too).  The goal (≥ 0.9) is judged on the same-physics "
             "ceiling; the ratio to the bare ceiling is the whole price of the sweep, disturbances included.", "",
             "| controller | ceiling [trial-steps/s] | same-physics ceiling | MuJoCo sweep [trial-steps/s] | sweep / "
             "same-physics ceiling (goal ≥ 0.9) | sweep / ceiling | analytic sweep [trial-steps/s] | analytic / "
             "ceiling (goal ≥ 25 for smc-sat, iansmc) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    verdict = {}
    for c in CONTROLLERS:
        d = rows[c]
        rm = med([m / ce for m, ce in zip(d["mujoco"], d["ceiling"])])
        rd = med([m / ce for m, ce in zip(d["mujoco"], d["ceiling_d"])])
        ra = med([a / ce for a, ce in zip(d["analytic"], d["ceiling_a"])])
        verdict[c] = (rd, ra)
        goal_a = "yes" if ra >= 25 else "no"
        goal_a = goal_a if c != "nnsmc" else "(no goal)"
        lines.append(f"| {c} | {med(d['ceiling']):.3g} | {med(d['ceiling_d']):.3g} | {med(d['mujoco']):.3g} | "
                     f"**{rd:.2f}** ({'met' if rd >= 0.9 else 'not met'}) | {rm:.2f} | {med(d['analytic']):.3g} | "
                     f"**{ra:.1f}** {goal_a} |")
    lines += ["", "Where the MuJoCo sweep's time goes, in CPU time per step of all 256 trials on one thread (less "
              "disturbed by other processes than the wall-clock ratios above; medians): each group's closed loop "
              "timed whole, then its MuJoCo calls alone (`mj_setState`, `mj_step`, `mj_getState` per trial, zero "
              "force, so a different trajectory); the difference is the loop's own work (state checks, law, metrics, "
              "disturbances).  It is the difference of two measurements of ~2-3 ms each: values below ~50 µs are "
              "within their noise.", "",
              "| controller | loop's own work per step [µs] | MuJoCo calls per step [µs] | MuJoCo / (MuJoCo + loop) |",
              "|---|---:|---:|---:|"]
    for c in CONTROLLERS:
        py, mjc = med(rows[c]["py"]) * 1e6, med(rows[c]["mj"]) * 1e6
        lines.append(f"| {c} | {py:.0f} | {mjc:.0f} | {mjc / (mjc + py):.2f} |")
    lines += ["", "| 10 000-trial sweep, 2 workers | duration | wall [s] | peak RSS parent [MiB] | peak RSS largest worker [MiB] | goal ≤ 1024 MiB |",
              "|---|---|---:|---:|---:|---|"]
    for plant, (c, dur) in (("analytic", ("nnsmc", 5.0)), ("mujoco", ("smc-sat", 0.2))):
        m = mem[plant]
        ok = "met" if max(m["parent"], m["worker"]) <= 1024 else "not met"
        lines.append(f"| {plant}, {c} | {dur:g} s | {m['seconds']:.1f} | {m['parent']:.0f} | {m['worker']:.0f} | {ok} |")
    lines += ["", "Metrics are streamed (a few numbers per trial), so memory does not grow with the duration; a chunk "
              "holds its trials' state, controllers and, for MuJoCo, its 256 models.  The analytic step is bound by "
              "libm: with all of the paper's disturbances a trial's step evaluates 19 sin/cos (~9 ns each): theta's "
              "pair at each of the four RK4 stages (the first shared with the law), cos y and cos y_dot of the state "
              "terms at each stage, and the time term's sine at t, t + dt/2 (the two middle stages share it) and "
              "t + dt; iansmc adds one exp per RBF node (5); nnsmc's bound is its network, 27 Gaussian nodes, i.e. "
              "27 exp and three 27-term dot products per trial and step, more than the whole RK4 step.  Beyond the "
              f"steps (measured in this run, iansmc): an analytic trial costs {draw * 1e3:.2f} ms to draw and build "
              f"(numpy's SeedSequence and PCG64 for each of its 5 random parameters: {draw_share:.0f} % of a 10 s "
              f"trial's time in a worker) and each worker {start:.2f} s to start (an interpreter, nnsmc, numba, whose "
              "first compiled call imports scipy.linalg).  docs/sweeps.md §9 says what bounds the MuJoCo ratio.", END]
    section = "\n".join(lines)
    print(section)
    if not args.no_write:
        path = ROOT / "BENCHMARKS.md"
        text = path.read_text(encoding="utf-8") if path.is_file() else "# Benchmarks\n"
        if START in text and END in text:
            head, rest = text.split(START, 1)
            _, tail = rest.split(END, 1)
            text = head + section + tail
        else:
            text = text.rstrip("\n") + "\n\n" + section + "\n"
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
