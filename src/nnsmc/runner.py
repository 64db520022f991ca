"""The closed loop, identical for both plants.

Per step k (t_k = k dt, never accumulated): measure x_k, stop if it is
non-finite or (stabilising controllers) |theta| > theta_limit, compute u_k once,
record (t_k, x_k, u_k, signals), then advance the plant one step with u_k held
(zero-order hold).  Row k of the trajectory is therefore the state at t_k and
the force held from t_k to t_{k+1}; the last row's force is computed but never
applied.

This loop is the engine for one trial.  Where the plant (``run_compiled``) and
the controller's law (``fast()``) can, and no fault is applied, whole stretches
of it run in compiled code (:func:`nnsmc.kernels.run_one`: the very law, plant
step and checks, rows written in place); the Python body below runs the steps
that decide something (a failing step, nnsmc's first call) and every step of
the rest (faults, the swing-up, Python laws).  ``simulate(..., compiled=False)``
steps every row in Python: the same bits (tests/test_compiled_run.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MethodType
from typing import Any

import numpy as np

from . import kernels
from . import metrics as metrics_mod
from .config import RunConfig, resolve
from .controllers import Controller, controller_class
from .errors import InputError
from .faults import Actuator, Faults, Sensor
from .model import State
from .plants import Plant
from .plants.analytic import AnalyticPlant
from .resources import check_trajectory_fits, row_chunks, trajectory_buffer

BASE_COLUMNS = ("t", "y", "y_dot", "theta", "theta_dot", "u")
FLUSH_MASK = 2**14 - 1  # Python-stepped rows move from the list into an array every 16384 steps


@dataclass
class RunResult:
    """Trajectory, metrics and failure information of one run."""

    columns: tuple[str, ...]
    data: np.ndarray
    metrics: dict[str, Any]
    reason: str | None = None
    config: RunConfig | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    @property
    def t(self) -> np.ndarray:
        return self.data[:, 0]

    @property
    def x(self) -> np.ndarray:
        return self.data[:, 1:5]

    @property
    def u(self) -> np.ndarray:
        return self.data[:, 5]

    @property
    def diverged(self) -> bool:
        return bool(self.metrics["diverged"])


def make_plant(cfg: RunConfig, integrator: str = "rk4") -> Plant:
    """The true plant of ``cfg`` (nominal parameters with the mass error, plus the scenario)."""
    dt = cfg.run["dt"].value
    if cfg.plant == "mujoco":
        from .plants.mujoco_plant import MujocoPlant  # imports mujoco only when needed

        return MujocoPlant.from_config(cfg, integrator)  # the twin or --model, unmodelled dynamics
    return AnalyticPlant(cfg.true_params(), cfg.scenario_obj(), dt, integrator=integrator)


def make_controller(cfg: RunConfig) -> Controller:
    """The controller of ``cfg``, built on the *nominal* plant only, at its control period.

    A controller that declares ``INJECTED`` controllers (the swing-up's ``catch``) gets
    each built here: :func:`inner_config` of the named controller.
    """
    cls = controller_class(cfg.controller)
    params = cfg.controller_params()
    inner = {kw: make_controller(inner_config(cfg, params[name], params.get("u_max")))
             for kw, name in cls.INJECTED.items()}
    return cls(params, cfg.nominal_params(), cfg.control_period, cfg.run["yd"].value, **inner)


def inner_config(cfg: RunConfig, controller: str, u_max: float | None = None) -> RunConfig:
    """``controller``'s default design for ``cfg``'s system, nominal plant, control period and target.

    ``u_max`` is passed on when the inner controller declares one.
    """
    cls = controller_class(controller)
    nominal = cfg.nominal_params()
    sets: dict[str, Any] = {k: repr(float(v)) for k, v in nominal.as_dict().items()}
    if u_max is not None and "u_max" in cls.PARAMS:
        sets["u_max"] = repr(float(u_max))
    period = cfg.control_period
    return resolve(system=cfg.system, controller=controller,
                   run_values={"dt": period, "duration": period, "yd": cfg.run["yd"].value}, sets=sets)


def fault_columns(faults: Faults | None) -> tuple[str, ...]:
    """The columns faults add to a trajectory: the commanded force, then the measured states."""
    if faults is None:
        return ()
    return (("u_cmd",) if faults.actuating else ()) + \
        (("y_meas", "y_dot_meas", "theta_meas", "theta_dot_meas") if faults.sensing else ())


def simulate(plant: Plant, controller: Controller, x0: State, n_steps: int, *, dt: float, yd: float,
             theta_limit: float | None = None, rail: float | None = None, control_every: int = 1,
             faults: Faults | None = None, rng: np.random.Generator | None = None,
             compiled: bool = True, coords: tuple = metrics_mod.CART_POLE_COORDS,
             spool_dir: str | None = None) -> RunResult:
    """Run ``n_steps`` steps of the closed loop and return the trajectory and metrics.

    Parameters
    ----------
    plant : Plant
        True plant; must have been built with time step ``dt``.
    controller : Controller
        Sees only ``(t, x_measured)``.
    x0 : tuple of 4 floats
    n_steps : int
        Number of steps; the trajectory has ``n_steps + 1`` rows unless the run fails.
    theta_limit : float, optional
        Failure threshold on |theta| for stabilising controllers; ``None`` disables it.
    rail : float, optional
        The cart must keep ``|y| <= rail`` (every controller); ``None``: no rail.
    control_every : int
        The controller runs every ``control_every`` steps; its force is held in between.
    faults : Faults, optional
        Sensor and actuator faults; ``None`` or all defaults take the fault-free path.
    rng : numpy.random.Generator, optional
        The run's only source of randomness (sensor noise); required when noisy.
    compiled : bool
        Run the stretches that can be compiled in compiled code (default; the rows are the
        same bits); ``False`` steps every row in Python, the reference the tests compare with.
    spool_dir : str, optional
        Where a trajectory too large for memory is spooled (:func:`nnsmc.resources.trajectory_buffer`;
        default: the system's temporary directory).  The rows, the metrics and every pass over
        them are the same either way; a spooled run's ``data`` is a :class:`numpy.memmap`.
    """
    if n_steps < 0:
        raise InputError(f"n_steps = {n_steps!r} is not allowed: it must be >= 0")
    if control_every < 1:
        raise InputError(f"control_every = {control_every!r} is not allowed: it must be >= 1")
    names = tuple(controller.signal_names)
    sense = act = None
    extra_names = fault_columns(faults)
    if faults is not None and faults.sensing:
        if faults.noisy and rng is None:
            raise InputError("sensor noise needs a seeded random generator (rng)")
        sense = Sensor(faults, dt, x0, rng if rng is not None else np.random.default_rng(0))
    if faults is not None and faults.actuating:
        act = Actuator(faults)
    width = len(BASE_COLUMNS) + len(names) + len(extra_names)
    # Every row goes into one array of the longest run (a faulted step adds a row), in memory or
    # spooled to disk: compiled stretches write it in place, Python-stepped rows are copied in.
    rec = trajectory_buffer(n_steps + 2, width, spool_dir)
    reserve = getattr(plant, "reserve", None)
    if reserve is not None:  # a plant that logs per row (MuJoCo's end-stop contacts) keeps it alike
        reserve(n_steps + 2, spool_dir)
    nan_signals = tuple(math.nan for _ in names + extra_names)
    # The Python-stepped rows go one after another into one flat list of floats: a list of row
    # tuples would add a tracked object a step and set off the garbage collector
    # every few hundred steps (~0.1 µs a step; benchmarks/bench_step.py).
    flat: list[float] = []
    record = flat.extend
    filled = [0]  # rows of rec written so far

    def mismatch() -> ValueError:
        return ValueError(f"controller {controller.name!r}: its signals do not match its "
                          f"{len(names)} signal_names {names}")

    def flush() -> None:
        if len(flat) % width:
            raise mismatch()
        if flat:
            rows = len(flat) // width
            first = filled[0]
            if first + rows > len(rec):
                raise mismatch()
            rec[first:first + rows] = np.array(flat, dtype=float).reshape(-1, width)
            filled[0] = first + rows
            flat.clear()

    def fault_row(k_next: int) -> tuple[float, ...]:
        """Row ``k_next`` after the plant faulted in the step to it: after a MuJoCo reset the state is meaningless."""
        return (k_next * dt, math.nan, math.nan, math.nan, math.nan, math.nan) + nan_signals

    def bad_force(u_value: float) -> str:
        return f"controller returned a non-finite force ({u_value})"

    reason: str | None = None
    faulted = False
    lim = theta_limit if (theta_limit is not None and controller.stabilising) else math.inf
    rail_lim = rail if rail is not None else math.inf
    plant.reset(x0)
    controller.reset()
    step = plant.step
    state = plant.state
    fault_of = plant.fault
    # The same call as ``controller(t, x)`` (the class's __call__), but ~0.1 µs a
    # step cheaper: calling an instance goes through the type's call slot.
    control = MethodType(type(controller).__call__, controller)
    # Whole stretches of the loop run compiled (kernels.run_one: the same law and plant step,
    # the same checks) when the plant and the law can, and there are no faults to apply;
    # the Python steps below run the rest: a failing step, nnsmc's first call, Python laws.
    # Decided once: asked every step, a Python law or a plant that cannot compile would pay for the question.
    compiles = compiled and sense is None and act is None and bool(getattr(plant, "compiles", False)) and \
        bool(getattr(type(controller), "has_compiled_law", lambda: False)())  # any callable with signals may control
    compiled_steps = plant.run_compiled if compiles else None
    law_of = controller.fast if compiles else None
    u_held = np.zeros(1)
    u = u_cmd = 0.0
    extras: tuple[float, ...] = ()
    fault = plant.fault()  # e.g. MuJoCo warned while computing the initial state
    k = 0
    try:
        while True:
            law = law_of() if compiled_steps is not None and fault is None else None
            if law is not None:
                flush()
                if filled[0] != k:
                    raise mismatch()
                u_held[0] = u
                sig = np.array(controller.signals, dtype=float)
                done = compiled_steps(k, n_steps, law, u_held, sig, rec, th_lim=lim, rail=rail_lim,
                                      control_every=control_every)
                if done is None:  # the plant could not after all: Python from here on
                    compiled_steps = None
            else:
                done = None
            if done is not None:
                k1, how = done
                last = min(k1, n_steps + 1)
                filled[0] = last
                signals = tuple(sig.tolist())
                for first, end in list(row_chunks(last - k)) or [(0, 0)]:  # the law's forces, a chunk at a time
                    rows = np.arange(k + first, k + end)
                    controller.after_fast(rec[k + first:k + end, 5][rows % control_every == 0], signals)
                if how == kernels.BAD_FORCE:
                    controller.after_fast(u_held[:1].copy(), signals)
                u = float(u_held[0])
                if how == kernels.RANGE_DONE:
                    k = n_steps
                    break
                if how == kernels.BAD_FORCE:
                    reason = bad_force(u)
                    record((k1 * dt, *state(), math.nan) + controller.signals)
                    k = k1
                    break
                if how != kernels.STATE_CHECK:  # MuJoCo reset or warned in the step to row k1
                    reason, faulted = plant.fault(), True
                    record(fault_row(k1))
                    k = k1 - 1
                    break
                k = k1  # the Python step below decides row k
            t = k * dt
            x = state()
            y, yv, th, thv = x
            s = y + yv + th + thv
            if s - s != 0.0 or fault is not None:  # NaN or inf anywhere in x
                reason = fault or "non-finite state"
                record((t, y, yv, th, thv, math.nan) + nan_signals)
                break
            if not abs(th) <= lim:
                reason = metrics_mod.passive_limit_reason(th, lim, coords)
                record((t, y, yv, th, thv, math.nan) + nan_signals)
                break
            if not abs(y) <= rail_lim:
                reason = metrics_mod.rail_reason(y, rail_lim, coords)
                record((t, y, yv, th, thv, math.nan) + nan_signals)
                break
            if k % control_every == 0:
                xm = sense(x) if sense is not None else x
                u_cmd = control(t, xm)
                if u_cmd - u_cmd != 0.0:
                    reason = bad_force(u_cmd)
                    record((t, y, yv, th, thv, math.nan) + controller.signals + nan_signals[len(names):])
                    break
                if act is not None or sense is not None:
                    extras = ((u_cmd,) if act is not None else ()) + (tuple(xm) if sense is not None else ())
                u = act(t, u_cmd) if act is not None else u_cmd
            elif act is not None:
                u = act(t, u_cmd)  # the held command meets the fault state of this step
            record((t, y, yv, th, thv, u) + controller.signals + extras)
            if k == n_steps:
                break
            if not k & FLUSH_MASK:  # a list of Python floats takes 4x the array's memory: bound it
                flush()
            step(u)
            fault = fault_of()
            if fault is not None:
                reason = fault
                faulted = True
                record(fault_row(k + 1))
                break
            k += 1
    finally:
        plant.close()
    flush()
    n_rows = k + 2 if faulted else k + 1
    if filled[0] != n_rows:
        raise mismatch()
    # in memory, a run that stopped early keeps no unused rows
    data = rec[:n_rows] if isinstance(rec, np.memmap) or 2 * n_rows > len(rec) else rec[:n_rows].copy()
    diverged = reason is not None
    t_fail = float(data[-1, 0]) if diverged else None
    m = metrics_mod.compute(data[:, 0], data[:, 1:5], data[:, 5], yd, dt, diverged, t_fail)
    m["reason"] = reason
    return RunResult(columns=BASE_COLUMNS + names + extra_names, data=data, metrics=m, reason=reason)


def preflight(cfg: RunConfig, runs: int = 1, spool_dir: str | None = None) -> Controller:
    """Everything ``run(cfg)`` would refuse before simulating, without simulating: the controller
    (which may refuse its parameters), the plant (an MJCF that MuJoCo cannot compile with these
    parameters) and the room its trajectory needs, in memory or spooled to ``spool_dir``
    (``runs`` such trajectories held at once)."""
    controller = make_controller(cfg)
    make_plant(cfg).close()  # a MuJoCo model compiles in milliseconds
    width = len(BASE_COLUMNS) + len(controller.signal_names) + len(fault_columns(cfg.faults_obj()))
    if cfg.plant == "mujoco" and cfg.mujoco_values().get("end_stops"):
        width = 2 * width + 4  # the contact log (2 columns) and the trajectory again with it (MujocoPlant.annotate)
    check_trajectory_fits(runs * (cfg.n_steps + 2), width, spool_dir=spool_dir)
    return controller


def run(cfg: RunConfig, integrator: str = "rk4", spool_dir: str | None = None) -> RunResult:
    """Build the plant and controller of ``cfg`` and simulate.

    The run's randomness (sensor noise) comes from one generator seeded with the
    run's ``seed``, so the same configuration gives the same bytes.  A trajectory too
    large for memory is spooled to ``spool_dir`` (:func:`simulate`).
    """
    plant = make_plant(cfg, integrator)
    controller = make_controller(cfg)
    result = simulate(
        plant, controller, cfg.run["x0"].value, cfg.n_steps,
        dt=cfg.run["dt"].value, yd=cfg.run["yd"].value, theta_limit=cfg.run["theta_limit"].value,
        rail=cfg.run["rail"].value, control_every=cfg.control_every, faults=cfg.faults_obj(),
        rng=np.random.default_rng(cfg.run["seed"].value), coords=coords_of(cfg.system), spool_dir=spool_dir,
    )
    result.config = cfg
    result.columns = base_columns(cfg) + tuple(result.columns[len(BASE_COLUMNS):])
    return annotate(result, plant, controller)


def coords_of(system: str) -> tuple:
    """``((x1 name, unit), (x3 name, unit))`` of ``system``: the coordinates a failure names."""
    from . import systems

    c = systems.get(system).coordinates
    return (c[0], c[2])


def base_columns(cfg: RunConfig) -> tuple[str, ...]:
    """``t``, the system's coordinates ``x1 .. x4`` and ``u``: the first trajectory columns
    (:data:`BASE_COLUMNS` for the cart-pendulum)."""
    return ("t",) + cfg.system_obj.coordinate_names + ("u",)


def annotate(result: RunResult, plant: Plant, controller: Controller) -> RunResult:
    """Add what only the plant or the controller knows to a finished run, through their ``annotate(result)``.

    MuJoCo contacts and actuator saturation; a swing-up's hand-over and its own failure rules.
    """
    for part in (plant, controller):
        hook = getattr(part, "annotate", None)
        if hook is not None:
            hook(result)
    return result
