"""The batched closed loop: the rules of :func:`nnsmc.runner.simulate` for many trials at once.

Per step ``k`` (``t = k dt``) for the active trials: a trial whose state is
non-finite, or (stabilising controllers) has ``|theta| > theta_limit``, stops
at row ``k``; the controller computes every remaining force once; a trial whose
force is non-finite stops at row ``k``; the row is added to the streaming
metrics; the plant advances with the forces held; a trial whose MuJoCo
simulation was reset stops after row ``k``.  A stopped trial leaves the batch
(every per-trial array is compacted), so it costs nothing more and never stops
the others.  The failure reasons are the runner's strings.

``y_err_late_max`` needs the run's end in advance (:mod:`nnsmc.metrics`):
trials that stop early are run a second time, alone among themselves, with
their own second half; the rest of their metrics must come out identical, which
is checked.

:func:`run_chunk` runs one chunk of one controller and returns its table
columns; it is what the local and Dask executors call.

Progress within a chunk: the loop yields the step it has reached after every
compiled stretch of steps (a step where Python runs it), and the driver hands
that to a :class:`Ticker`, which calls the caller's ``report(done)``
(``done``: trials' worth of the chunk's first pass) at most every
:data:`REPORT_EVERY_S` and at every :data:`REPORT_FRACTION` of the chunk.  It
reads a clock between steps and never touches the arithmetic, so the results
are the same bits with or without a report.  A stretch ends where the ticker
next looks at the clock (the driver sends that step into the loop, in a chunk
driven by one thread; a MuJoCo stretch also ends every 256 steps, at its
warning counts), or runs to the end when nobody reports.
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time
from functools import lru_cache
from typing import Any, Callable, Sequence

import numpy as np

from ..errors import RunFailed
from ..metrics import CART_POLE_COORDS, METRIC_KEYS, passive_limit_reason, rail_reason
from ..runner import RunResult, annotate, coords_of, make_controller, simulate
from .batch_controllers import compiled_law_of, make_batch_controller
from ..plants.analytic import BatchAnalyticPlant, trig_of
from ..kernels import all_finite, state_ok
from ..kernels import RANGE_DONE, TIME_STUCK
from .spec import SweepSpec, Trial, build_spec
from ..metrics import Accumulators, late_start_row

Arr = np.ndarray
TIMING_COLUMNS = ("chunk_wall_s", "worker")
# trials per group of a MuJoCo chunk (run_trials): small enough that a group's models and
# datas stay in one core's cache between its steps (chosen, measured: docs/sweeps.md §9)
GROUP_SIZE = 16
# progress within a chunk (chosen): a report at least every 0.2 s of work and at every 5 % of the chunk,
# so the bar moves several times a second and a quick sweep still shows its steps
REPORT_EVERY_S = 0.2
REPORT_FRACTION = 0.05

Report = Callable[[float], None]


class Ticker:
    """Turns the steps reached by a chunk's loops into calls of ``report(done)``.

    ``done`` is the chunk's first pass in trials: loop ``g`` of ``sizes[g]``
    trials at step ``k`` of ``n_steps`` counts ``sizes[g] * k / n_steps``.  The
    loops may run on several threads; the reports are serialised and never go
    back.  A tick costs one comparison until the loop's next due step, which is
    set from the loop's own pace (about twice per :data:`REPORT_EVERY_S`, and at
    least every :data:`REPORT_FRACTION` of the run): the clock is read only then.
    """

    def __init__(self, report: Report | None, sizes: Sequence[int], n_steps: int) -> None:
        self.report, self.sizes, self.n_steps = report, list(sizes), max(1, n_steps)
        now = time.monotonic()
        self.steps = [0] * len(self.sizes)
        self.due = [1] * len(self.sizes)  # the step at which loop g next looks at the clock
        self.seen = [(0, now)] * len(self.sizes)  # loop g's step and time at its last look
        self.max_stride = max(1, int(REPORT_FRACTION * self.n_steps))
        self.step_of = REPORT_FRACTION * sum(self.sizes) * self.n_steps  # trial-steps between two reports
        self.last, self.last_t = 0.0, now
        self.lock = threading.Lock()

    def __call__(self, group: int, k: Any) -> None:
        if self.report is None:
            return
        if k < self.due[group]:
            self.steps[group] = k
            return
        with self.lock:  # one thread at a time, so the reported values never go back
            k = min(int(k), self.n_steps)
            self.steps[group] = k
            now = time.monotonic()
            k0, t0 = self.seen[group]
            pace = (k - k0) / (now - t0) if now > t0 else 0.0  # this loop's steps per second
            self.seen[group] = (k, now)
            self.due[group] = k + min(self.max_stride, max(1, int(pace * REPORT_EVERY_S / 2)))
            work = sum(n * s for n, s in zip(self.sizes, self.steps))
            if work > self.last and (work - self.last >= self.step_of or now - self.last_t >= REPORT_EVERY_S
                                     or k == self.n_steps):
                self.last, self.last_t = work, now
                self.report(work / self.n_steps)

    def end(self, group: int) -> None:
        """Loop ``group`` has ended (its trials all stopped, or the last step was taken)."""
        self(group, self.n_steps)


def simulate_batch(plant: Any, ctrl: Any, n_steps: int, *, dt: float, yd: float, theta_limit: float | None,
                   late_start: Arr, rail: float | None = None, control_every: int = 1,
                   coords: tuple = CART_POLE_COORDS) -> list[dict[str, Any]]:
    """Run ``n_steps`` steps of the closed loop for every trial; one outcome dict per trial.

    An outcome holds the metrics of :data:`nnsmc.metrics.METRIC_KEYS`, ``reason``
    and ``rows`` (the number of finite rows the metrics cover).
    """
    gen = _closed_loop(plant, ctrl, n_steps, dt=dt, yd=yd, theta_limit=theta_limit, late_start=late_start,
                       rail=rail, control_every=control_every, coords=coords)
    return _drive(gen)


def _drive(gen, tick: Ticker | None = None) -> list[dict[str, Any]]:
    """Run one closed loop (a generator that yields the step it reached) to its end."""
    due = None  # the step at which the ticker next looks at the clock: the loop's compiled stretches end there
    with np.errstate(all="ignore"):  # a diverging trial's NaN and inf are handled, not warned about
        while True:
            try:
                k = gen.send(due)
            except StopIteration as stop:
                if tick is not None:
                    tick.end(0)
                return stop.value
            if tick is not None:
                tick(0, k)
                due = tick.due[0]


def _closed_loop(plant: Any, ctrl: Any, n_steps: int, *, dt: float, yd: float, theta_limit: float | None,
                 late_start: Arr, rail: float | None = None, control_every: int = 1,
                 coords: tuple = CART_POLE_COORDS):
    """The loop of :func:`simulate_batch` as a generator (it yields while the plant steps)."""
    n = len(late_start)
    out: list[dict[str, Any] | None] = [None] * n
    ids = np.arange(n)
    acc = Accumulators(late_start, yd)
    lim = theta_limit if (theta_limit is not None and ctrl.stabilising) else math.inf
    rail_lim = rail if rail is not None else math.inf
    u = np.zeros(n)
    u_pending = None  # a force the law already computed for step k (its state has advanced)

    def finish(sel: Arr, diverged: bool, t_fail: float | None, reasons: Sequence[str | None]) -> None:
        for j, (i, m) in enumerate(zip(sel.tolist(), acc.finish(sel, dt, diverged))):
            out[int(ids[i])] = {**m, "diverged": diverged, "t_fail": t_fail, "reason": reasons[j], "rows": acc.rows}

    def compact(keep: Arr) -> None:
        nonlocal ids, u, u_pending
        ids = ids[keep]
        u = u[keep]
        if u_pending is not None:
            u_pending = u_pending[keep]
        plant.take(keep)
        ctrl.take(keep)
        acc.take(keep)

    def fault_after_step(k_next: int) -> bool:
        """Stop the trials the plant faulted in the step just taken; False when none is left."""
        f = plant.fault()
        if f is not None:
            mask, reasons = f
            finish(np.flatnonzero(mask), True, k_next * dt, reasons)
            compact(~mask)
        return bool(len(ids))

    # the batched plants run whole steps of this loop in compiled code (kernels.run_steps, run_batch)
    # until the loop needs Python; what they do per step is exactly the body below
    fast_forward = getattr(plant, "fast_forward", None)
    fault = plant.fault()  # MuJoCo may warn while computing the initial state
    k = 0
    due = None  # sent by the driver: where the next compiled stretch must end for a progress report (None: anywhere)
    # numpy's error state is per thread: the drivers set it around each step (a loop may move between threads)
    while k <= n_steps:
        if fast_forward is not None and fault is None and u_pending is None and 0 < k < n_steps:
            k_last = n_steps if due is None else min(n_steps, max(int(due), k + 1))
            k1, how, u_pending = fast_forward(k, k_last, ctrl, acc, u, th_lim=lim, rail=rail_lim,
                                              control_every=control_every)
            if how < 0:  # no compiled law (after step 0 it stays so) or no trial: Python steps to the end
                fast_forward = None
            if k1 > k:
                k = k1
                due = yield k  # another group may take the thread
                if not fault_after_step(k):
                    break
                if how == RANGE_DONE or how == TIME_STUCK:
                    continue  # nothing pending at step k: fast again (or the last step)
        t = k * dt
        y, v, th, w = plant.state()
        # one compiled pass; an overflowing sum of finite values only sends the step to the exact masks
        ok = fault is None and state_ok(y, v, th, w, lim, rail_lim)
        if not ok:  # the masks, only on the (rare) steps where some trial may fail
            s = y + v + th + w
            bad = ~np.isfinite(s)  # NaN or inf anywhere in x
            if fault is not None:
                bad |= fault[0]
            fail = bad | ~(np.abs(th) <= lim) | ~(np.abs(y) <= rail_lim)
            if fail.any():
                sel = np.flatnonzero(fail)
                faults = dict(zip(np.flatnonzero(fault[0]).tolist(), fault[1])) if fault is not None else {}
                reasons = [faults.get(i) or "non-finite state" if bad[i] else
                           passive_limit_reason(float(th[i]), lim, coords)
                           if not abs(float(th[i])) <= lim else rail_reason(float(y[i]), rail_lim, coords)
                           for i in sel.tolist()]
                finish(sel, True, t, reasons)
                keep = ~fail
                compact(keep)
                if not len(ids):
                    break
                y, v, th, w = y[keep], v[keep], th[keep], w[keep]
        fault = None
        trig = trig_of(th)  # shared by the law and the analytic plant's first RK4 stage
        if k % control_every == 0:
            if u_pending is not None:  # computed by the compiled loop at this very step
                u, u_pending = u_pending, None
            else:
                u = ctrl(t, y, v, th, w, trig)
            if not all_finite(u):
                badu = ~np.isfinite(u)
                if badu.any():
                    sel = np.flatnonzero(badu)
                    finish(sel, True, t, [f"controller returned a non-finite force ({float(u[i])})" for i in sel])
                    keep = ~badu
                    compact(keep)
                    if not len(ids):
                        break
                    y, th = y[keep], th[keep]
                    trig = (trig[0][keep], trig[1][keep])
        acc.confirm(y, th, u)
        if k == n_steps:
            finish(np.arange(len(ids)), False, None, [None] * len(ids))
            break
        plant.step_begin(u, k, trig)
        due = yield k
        plant.step_end()
        k += 1
        if not fault_after_step(k):
            break
    plant.close()
    return out


def make_batch_plant(spec: SweepSpec, trials: Sequence[Trial]) -> Any:
    dt = spec.run["dt"]
    x0 = np.array([t.x0 for t in trials], dtype=float)
    params = [t.params for t in trials]
    scens = [t.scenario for t in trials]
    if spec.plant == "mujoco":
        from .mujoco_batch import BatchMujocoPlant

        return BatchMujocoPlant(params, scens, x0, dt, yd=spec.run["yd"])
    return BatchAnalyticPlant(params, scens, x0, dt)


def single_trial(spec: SweepSpec, controller: str, trial: Trial) -> RunResult:
    """The trial with the single-run code path (the runner, the plant classes of ``nnsmc run``)."""
    cfg = spec.configs[controller]
    dt = spec.run["dt"]
    if spec.plant == "mujoco":
        from ..plants.mujoco_plant import MujocoPlant

        plant = MujocoPlant(trial.params, trial.scenario, dt, yd=spec.run["yd"])
    else:
        from ..plants.analytic import AnalyticPlant

        plant = AnalyticPlant(trial.params, trial.scenario, dt)
    ctrl = make_controller(cfg)
    result = simulate(plant, ctrl, trial.x0, cfg.n_steps, dt=dt, yd=spec.run["yd"],
                      theta_limit=spec.run["theta_limit"], rail=spec.run["rail"], control_every=cfg.control_every,
                      coords=coords_of(spec.system))
    return annotate(result, plant, ctrl)  # as nnsmc run: a swing-up's own failure rules, for one


def run_trials(spec: SweepSpec, controller: str, trials: Sequence[Trial], nthread: int = 1,
               report: Report | None = None) -> list[dict[str, Any]]:
    """Outcomes of ``trials`` (in order) under ``controller``, with exact ``y_err_late_max``.

    A controller without a compiled law (a plain Python :class:`~nnsmc.controllers.Controller`)
    takes the slow path: each trial runs alone through :func:`single_trial`, the loop of
    ``nnsmc run``, so its row is what ``nnsmc run`` gives for that plant.

    With the MuJoCo plant the trials are split into groups of at most
    :data:`GROUP_SIZE`, each with its own closed loop,
    which runs whole stretches of steps in compiled code
    (:func:`nnsmc.kernels.run_steps`); ``nthread`` Python threads take
    the groups from one queue (:func:`_drive_threads`) and never wait for each
    other, and the compiled code releases the GIL.  Small groups keep their models
    and data in the core's cache, and a core slowed by other load only takes fewer
    groups (docs/sweeps.md §9).  A trial's result does not depend on its group or
    thread, so the outcomes are the same bits either way (the tests compare them).

    ``report(done)``, if given, is called as the first pass advances (:class:`Ticker`);
    the second run of the trials that stopped early is not counted.
    """
    if not compiled_law_of(controller):
        tick = Ticker(report, [1] * len(trials), 1)
        res = []
        for j, t in enumerate(trials):
            r = single_trial(spec, controller, t)
            res.append({**r.metrics, "rows": len(r.data)})
            tick.end(j)
        return res
    cfg = spec.configs[controller]
    n_steps, dt = cfg.n_steps, spec.run["dt"]
    kw = dict(dt=dt, yd=spec.run["yd"], theta_limit=spec.run["theta_limit"], rail=spec.run["rail"],
              control_every=cfg.control_every, coords=coords_of(spec.system))
    grouped = spec.plant == "mujoco"

    def loop(group: Sequence[Trial], late: Arr):
        # built on its first step, so that the threads compile the groups' models in parallel
        plant = make_batch_plant(spec, group)
        return (yield from _closed_loop(plant, make_batch_controller(cfg, len(group)), n_steps, late_start=late,
                                        **kw))

    def once(group: Sequence[Trial], late: Arr, rep: Report | None = None) -> list[dict[str, Any]]:
        n_groups = min(len(group), max(nthread, -(-len(group) // GROUP_SIZE))) if grouped else 1
        if n_groups < 2:
            return _drive(loop(group, late), Ticker(rep, [len(group)], n_steps) if rep else None)
        parts = np.array_split(np.arange(len(group)), n_groups)
        gens = [loop([group[i] for i in idx], late[idx]) for idx in parts]
        tick = Ticker(rep, [len(idx) for idx in parts], n_steps) if rep else None
        return [r for part in _drive_threads(gens, nthread, tick) for r in part]

    full = late_start_row(n_steps + 1, dt)
    res = once(trials, np.full(len(trials), full, dtype=np.int64), report)
    early = [i for i, r in enumerate(res) if r["rows"] != n_steps + 1 and r["rows"] > 0]
    if early:
        again = once([trials[i] for i in early], np.array([late_start_row(res[i]["rows"], dt) for i in early]))
        for i, r in zip(early, again):
            same = {k: r[k] for k in r if k != "y_err_late_max"} == {k: res[i][k] for k in r if k != "y_err_late_max"}
            if not same:
                raise RunFailed(f"trial {trials[i].index} of {controller} did not repeat itself in its second run "
                                f"(the batched engine must be deterministic)")
            res[i] = r
    return res


def _drive_threads(gens: list, nthread: int, tick: Ticker | None = None) -> list[Any]:
    """Run closed loops to their ends on ``nthread`` threads that share one queue of steps.

    A loop is advanced by one thread at a time (it is in the queue once); a thread
    that takes a loop's step puts the loop back at the end.  The first exception
    stops every thread and is raised here.
    """
    import queue
    import threading

    todo: queue.SimpleQueue = queue.SimpleQueue()
    for i in range(len(gens)):
        todo.put(i)
    results: list[Any] = [None] * len(gens)
    left = [len(gens)]
    lock = threading.Lock()
    errors: list[BaseException] = []

    def stop_all() -> None:
        for _ in range(nthread):
            todo.put(None)

    def worker() -> None:
        with np.errstate(all="ignore"):  # numpy's error state is per thread, as in _drive
            work()

    def work() -> None:
        while True:
            i = todo.get()
            if i is None or errors:
                return
            try:
                k = next(gens[i])
            except StopIteration as stop:
                results[i] = stop.value
                if tick is not None:
                    tick.end(i)
                with lock:
                    left[0] -= 1
                    if left[0] == 0:
                        stop_all()
                continue
            except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
                with lock:
                    errors.append(exc)
                stop_all()
                return
            if tick is not None:
                tick(i, k)
            todo.put(i)

    threads = [threading.Thread(target=worker, name=f"nnsmc-batch-{j}", daemon=True)
               for j in range(min(nthread, len(gens)))]
    for th in threads:
        th.start()
    try:
        for th in threads:
            th.join()
    except BaseException as exc:  # Ctrl-C: stop the workers at their next step
        errors.append(exc)
        stop_all()
        raise
    if errors:
        raise errors[0]
    return results


def success_of(m: dict[str, Any], thresholds: dict[str, float],
               coords: tuple = CART_POLE_COORDS) -> tuple[bool, str | None]:
    """The success flag and, for a failed run, why (docs/sweeps.md), in the units of ``coords``
    (the actuated and the passive coordinate's name and unit)."""
    if m["diverged"]:
        return False, f"diverged: {m['reason']}"
    why = []
    for key, unit in (("y_err_late_max", coords[0][1]), ("theta_max", coords[1][1])):
        v, lim = m[key], thresholds[key]
        if v is None or not v <= lim:
            why.append(f"{key} = {'n/a' if v is None else format(v, '.4g')} {unit} > {lim:g} {unit}")
    return (not why), ("; ".join(why) or None)


@lru_cache(maxsize=8)
def _spec_from_json(text: str) -> SweepSpec:
    import json

    return build_spec(json.loads(text))


def spec_of(canonical: dict[str, Any] | SweepSpec) -> SweepSpec:
    """A spec from its canonical data (what workers receive), built once per process."""
    if isinstance(canonical, SweepSpec):
        return canonical
    import json

    return _spec_from_json(json.dumps(canonical, sort_keys=True))


def run_chunk(canonical: dict[str, Any] | SweepSpec, controller: str, chunk: int, nthread: int = 1,
              plugins: Sequence[str] = (), report: Report | None = None) -> dict[str, list]:
    """The result columns of chunk ``chunk`` of ``controller`` (a worker's task).

    ``plugins`` (:func:`nnsmc.plugins.load` names or files) are imported first, so a
    worker process finds a plugin's controller.  ``report(done)`` is told how many of
    the chunk's trials are done, as the chunk goes (:class:`Ticker`).
    """
    from ..plugins import load

    for p in plugins:
        load(p)
    t0 = time.perf_counter()
    spec = spec_of(canonical)
    trials = [spec.trial(i) for i in spec.chunk_indices(chunk)]
    res = run_trials(spec, controller, trials, nthread=nthread, report=report)
    if spec.plant == "mujoco":
        import gc

        from .mujoco_batch import release_memory

        gc.collect()
        release_memory()  # the chunk's models are freed: hand the heap back before the next chunk
    cols: dict[str, list] = {name: [] for name in result_columns(spec)}
    worker = f"{socket.gethostname()}:{os.getpid()}"
    for tr, m in zip(trials, res):
        ok, why = success_of(m, spec.success, coords_of(spec.system))
        row = {"controller": controller, "plant": spec.plant, "index": tr.index, "seed": tr.seed, "chunk": chunk,
               **tr.sampled, **{k: m[k] for k in METRIC_KEYS}, "reason": m["reason"], "success": ok, "failure": why}
        for k, v in row.items():
            cols[k].append(v)
    wall = time.perf_counter() - t0
    cols["chunk_wall_s"] = [wall] * len(trials)
    cols["worker"] = [worker] * len(trials)
    return cols


def result_columns(spec: SweepSpec) -> list[str]:
    """Column order of ``results.parquet``."""
    return (["controller", "plant", "index", "seed", "chunk", *spec.randomised, *METRIC_KEYS, "reason",
             "success", "failure"] + list(TIMING_COLUMNS))
