"""The MuJoCo plant: ``models/cartpole.xml`` stepped by MuJoCo.

The controller reads ``qpos``/``qvel`` and writes ``ctrl``; the scenario's
accelerations enter through MuJoCo's passive-force callback as generalised
forces ``M(q) a``, so that ``qacc`` gains exactly ``a`` at every RK4 stage,
as in the analytic model.  MuJoCo's callbacks are process-wide: only one
perturbed MuJoCo plant can be stepped at a time in a process (a second one
raises instead of silently sharing the callback).
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from ..errors import InputError, ModelError
from ..model import CartPoleParams, State
from ..scenarios import Scenario

MODEL_PATH = Path(__file__).resolve().parents[3] / "models" / "cartpole.xml"
# MuJoCo rejects a body with exactly zero inertia; this is the bob's about its centre
# (relative error in the hinge inertia 6e-12 for the paper's m L²).
POINT_INERTIA = 1e-12


def model_path() -> Path:
    """Path of the packaged MJCF twin (``models/cartpole.xml``)."""
    if MODEL_PATH.is_file():
        return MODEL_PATH
    raise ModelError(f"the MJCF twin is missing: {MODEL_PATH}")


def load_spec(path: str | Path | None = None) -> mujoco.MjSpec:
    """Parse an MJCF file into an editable :class:`mujoco.MjSpec`."""
    path = Path(path) if path is not None else model_path()
    if not path.is_file():
        raise ModelError(f"MJCF file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with a multi-line message
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"cannot load MJCF {path}: {first}") from None


INTEGRATORS = {"rk4": mujoco.mjtIntegrator.mjINT_RK4, "euler": mujoco.mjtIntegrator.mjINT_EULER}


def build_model(params: CartPoleParams, dt: float = 0.001, yd: float = 2.0, path: str | Path | None = None,
                integrator: str = "rk4") -> mujoco.MjModel:
    """Compile the twin with the given physical parameters.

    The parameters are written into the :class:`mujoco.MjSpec` and the model is
    recompiled: writing ``model.body_mass`` alone can be silently ignored by
    derived quantities (STYLE.md).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt = {dt!r} is not allowed: it must be a finite number > 0")
    spec = load_spec(path)
    try:
        cart, pole = spec.body("cart"), spec.body("pole")
        rod, bob = spec.geom("rod"), spec.geom("bob")
    except Exception:
        raise ModelError("the MJCF twin must have bodies 'cart', 'pole' and geoms 'rod', 'bob'") from None
    if cart is None or pole is None or rod is None or bob is None:
        raise ModelError("the MJCF twin must have bodies 'cart', 'pole' and geoms 'rod', 'bob'")
    cart.mass = params.M
    pole.mass = params.m
    pole.ipos = [0.0, 0.0, params.lc]
    inertia = params.J if params.J > 0 else POINT_INERTIA
    pole.inertia = [inertia, inertia, inertia]
    rod.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, params.L]
    bob.pos = [0.0, 0.0, params.L]
    spec.option.gravity = [0.0, 0.0, -params.g]
    spec.option.timestep = dt
    if integrator not in INTEGRATORS:
        raise InputError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}")
    spec.option.integrator = INTEGRATORS[integrator]
    for name in ("target", "target_post"):
        site = spec.site(name)
        if site is not None:
            site.pos = [yd, site.pos[1], site.pos[2]]
    # MjSpec.compile() fails ("Python exception raised") while a Python passive
    # callback is installed, e.g. by a perturbed plant that is being stepped;
    # lift it for the compilation only (single-threaded: nothing steps meanwhile).
    active = mujoco.get_mjcb_passive()
    if active is not None:
        mujoco.set_mjcb_passive(None)
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelError(f"cannot compile the MJCF twin: {str(exc).strip().splitlines()[0]}") from None
    finally:
        if active is not None:
            mujoco.set_mjcb_passive(active)


def full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Dense mass matrix at ``data``'s current position (after ``mj_forward``)."""
    out = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, out)
    return out


class MujocoPlant:
    """The MJCF twin with the true parameters and the scenario's disturbances.

    Parameters
    ----------
    params : CartPoleParams
        True plant parameters (mass error applied).
    scenario : Scenario
        Disturbance terms, applied through ``mjcb_passive`` at every RK4 stage.
    dt : float
        MuJoCo time step [s].
    yd : float
        Target position, only moves the visual marker.
    """

    name = "mujoco"

    def __init__(self, params: CartPoleParams, scenario: Scenario, dt: float, yd: float = 2.0,
                 path: str | Path | None = None, integrator: str = "rk4") -> None:
        self.params = params
        self.scenario = scenario
        self.dt = float(dt)
        self.model = build_model(params, dt, yd, path, integrator)
        self.data = mujoco.MjData(self.model)
        self._qpos = self.data.qpos
        self._qvel = self.data.qvel
        self._ctrl = self.data.ctrl
        # Memoryviews of the same MjData buffers (never reallocated) for step()
        # and state(): indexing one costs a third of a numpy scalar access, and
        # these run every step (benchmarks/bench_step.py).
        self._q_mv = memoryview(self._qpos)
        self._v_mv = memoryview(self._qvel)
        self._u_mv = memoryview(self._ctrl)
        self._callback_installed = False
        self._warning_installed = False
        self._previous_warning = None
        self._warning_log: list[str] = []
        self._pushes = bool(scenario.push_force)
        self._last_time = 0.0
        self._k = 0
        self._fault: str | None = None
        self._accel_buf = np.zeros(2)
        self._force_buf = np.zeros(2)

    # --- disturbance injection -------------------------------------------------
    def _stage_time(self, data: mujoco.MjData) -> float:
        """The RK4 stage's time computed as the analytic plant computes it.

        MuJoCo accumulates ``time += dt``; after 10 000 steps of 1 ms that is off by
        ulps from ``k dt``, enough to move a push's start or end by a whole stage.
        The stage (offset 0, dt/2 or dt) is read off MuJoCo's time and added to ``k dt``.
        """
        tk = self._k * self.dt
        off = data.time - self._last_time
        return tk if off < 0.25 * self.dt else tk + 0.5 * self.dt if off < 0.75 * self.dt else tk + self.dt

    def _passive(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        t, q, v = self._stage_time(data), data.qpos, data.qvel
        a_y, a_th = self.scenario.accel(t, q[0], v[0], q[1], v[1])
        self._accel_buf[0] = a_y
        self._accel_buf[1] = a_th
        mujoco.mj_mulM(model, data, self._force_buf, self._accel_buf)
        if self._pushes:
            qy, qth = self.scenario.push(t, q[1], self.params.L)
            self._force_buf[0] += qy
            self._force_buf[1] += qth
        data.qfrc_passive[:] += self._force_buf

    def _on_warning(self, message: str) -> None:
        # MuJoCo calls this instead of printing (and writing MUJOCO_LOG.TXT); a
        # warning means it zeroed a bad ctrl or reset a bad state: the step is void.
        self._warning_log.append(message.strip())

    def _install(self) -> None:
        if not self._warning_installed:
            self._previous_warning = mujoco.get_mju_user_warning()
            mujoco.set_mju_user_warning(self._on_warning)
            self._warning_installed = True
        if not self.scenario.active or self._callback_installed:
            return
        if mujoco.get_mjcb_passive() is not None:
            raise InputError("another perturbed MuJoCo plant is active in this process (mjcb_passive is in use)")
        mujoco.set_mjcb_passive(self._passive)
        self._callback_installed = True

    def close(self) -> None:
        """Remove the process-wide callbacks and check MuJoCo's counters.  Safe to call twice."""
        if self._callback_installed:
            mujoco.set_mjcb_passive(None)
            self._callback_installed = False
        if self._warning_installed:
            mujoco.set_mju_user_warning(self._previous_warning)
            self._warning_installed = False
            self._previous_warning = None

    def __enter__(self) -> "MujocoPlant":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; the runner closes explicitly
        try:
            self.close()
        except Exception:
            pass

    # --- Plant protocol --------------------------------------------------------
    def reset(self, x0: State) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self._qpos[0], self._qpos[1] = x0[0], x0[2]
        self._qvel[0], self._qvel[1] = x0[1], x0[3]
        self._warning_log.clear()
        self._install()
        mujoco.mj_forward(self.model, self.data)
        self._last_time = self.data.time
        self._k = 0
        self._fault = self._warning_text() if self._warning_log else None

    def step(self, u: float) -> None:
        self._u_mv[0] = u
        data = self.data
        mujoco.mj_step(self.model, data)
        # MuJoCo resets a bad state (time back to 0) or zeroes a bad ctrl and only
        # warns: the warning handler's log and time not advancing are the tells.
        t = data.time
        if self._warning_log or not t > self._last_time:
            self._fault = self._warning_text()
        self._last_time = t
        self._k += 1

    def state(self) -> State:
        q, v = self._q_mv, self._v_mv
        return (q[0], v[0], q[1], v[1])

    def fault(self) -> str | None:
        return self._fault

    def _warning_text(self) -> str:
        counters = self.warnings()
        text = "; ".join(dict.fromkeys(self._warning_log))  # unique, in order
        if counters and text:
            return f"{counters} ({text})"
        return counters or (f"MuJoCo warning: {text}" if text else "MuJoCo reset the simulation")

    def warnings(self) -> str | None:
        """MuJoCo's warning counters as one line, or ``None`` if there are none."""
        found = []
        for i in range(int(mujoco.mjtWarning.mjNWARNING)):
            n = self.data.warning[i].number
            if n:
                found.append(f"{mujoco.mjtWarning(i).name} x{n}")
        return ("MuJoCo warning: " + ", ".join(found)) if found else None
