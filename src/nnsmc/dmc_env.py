"""A ``dm_control.rl.control.Environment`` for nnsmc's twin (``models/cartpole.xml``), a Task per scenario.

So that a reinforcement-learning agent and nnsmc's controllers run on the same
environment, this module follows dm_control's own layout (``suite/cartpole.py``):

* :class:`Physics` subclasses ``dm_control.mujoco.Physics`` and only adds named
  read-outs (:meth:`~Physics.cart_position`, :meth:`~Physics.pole_angle`, ...,
  :meth:`~Physics.state` in nnsmc's ``x = (y, y_dot, theta, theta_dot)``) and the
  scenario's disturbances, those of ``nnsmc run --plant mujoco`` exactly: the
  data's ``userdata`` holds the scenario, and the one compiled ``mjcb_passive``
  of :mod:`nnsmc.plants.mujoco_disturbance` adds ``M(q) a(t, x)`` (pushes as their
  generalised force) at each of the four RK4 stages of **every physics step**,
  at the stage times ``k dt + (0, dt/2, dt/2, dt)`` (the physics step sets
  ``time = k dt`` first).  An episode with nnsmc's controller therefore follows
  ``nnsmc run``'s trajectory (tests/test_dmc_env.py compares them).
* :class:`CartPoleTask` (a ``dm_control.suite.base.Task``) per scenario
  (``none``, ``matched``, ``unmatched``) owns the initial state (the paper's
  ``(0, 0, 0.1, 0)`` plus ``y ~ U(±0.05) m``, ``theta ~ U(±0.02) rad`` drawn from
  its own seeded ``RandomState``), the observations (``position`` =
  ``(y, cos θ, sin θ)``, ``velocity`` = ``(ẏ, θ̇)``), the reward and the
  termination (the pole below horizontal, ``|θ| > π/2``, ends the episode with
  discount 0);
* the reward, in [0, 1] per step, as dm_control's cartpole builds it from
  ``rewards.tolerance``: ``upright · centred · small_control`` with
  ``upright = (1 + cos θ)/2``, ``centred = (1 + tolerance(y − yd, margin=2))/2``,
  ``small_control = (4 + tolerance(u/u_ref, margin=1, value_at_margin=0,
  sigmoid='quadratic'))/5`` and ``u_ref = (M + m) g · 0.2`` (42.8 N for the
  paper's plant, LQR's Bryson reference);
* :func:`load` builds the environment: the twin with the true parameters (the
  nominal ones times ``mass_scale``), physics step 1 ms (RK4), control step
  ``control_timestep`` (default 10 ms, an integer multiple, or dm_control
  refuses it), ``time_limit`` seconds.  The action is the force [N] (the twin's
  motor has gear 1 and no ``ctrlrange``: the action spec is unbounded);
* :func:`run_controller` runs one episode with an nnsmc controller built on the
  *nominal* plant (the paper's, without the mass error) at the control period.

dm_control is imported with ``MUJOCO_GL=disable`` unless a backend was chosen
(no rendering here, so no GL context and no GLFW warning).
"""

from __future__ import annotations

import collections
import math
import os
import sys
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from . import scenarios
from .errors import InputError
from .model import CartPoleParams, State
from .plants.mujoco_disturbance import N_USERDATA, ensure_installed
from .plants.mujoco_disturbance import userdata as disturbance_userdata
from .gym.reward import balance_reward, force_reference
from .plants.mujoco_model import build_model


def _import_dm_control() -> tuple[Any, Any, Any, Any]:
    if "dm_control._render" in sys.modules or os.environ.get("MUJOCO_GL"):
        from dm_control import mujoco as dm_mujoco
        from dm_control.rl import control
        from dm_control.suite import base
        from dm_control.utils import rewards
        return dm_mujoco, control, base, rewards
    os.environ["MUJOCO_GL"] = "disable"
    try:
        from dm_control import mujoco as dm_mujoco
        from dm_control.rl import control
        from dm_control.suite import base
        from dm_control.utils import rewards
    finally:
        del os.environ["MUJOCO_GL"]
    return dm_mujoco, control, base, rewards


dm_mujoco, control, base, rewards = _import_dm_control()

SCENARIOS = tuple(scenarios.PRESETS)
PHYSICS_DT = 0.001  # [s] the twin's RK4 step
CONTROL_DT = 0.01  # [s] default control step (10 physics steps)
TIME_LIMIT = 10.0  # [s] default episode length
FALL_ANGLE = math.pi / 2  # |theta| beyond this ends the episode


class Physics(dm_mujoco.Physics):
    """The twin's physics with named read-outs and the scenario's disturbances (module docstring)."""

    _scenario: scenarios.Scenario | None = None
    _lever: float = 0.3

    def set_disturbance(self, scenario: scenarios.Scenario | None, lever: float) -> None:
        """Disturb every following physics step with ``scenario`` (``None``: undisturbed)."""
        self._scenario = scenario if scenario is not None and scenario.active else None
        self._lever = float(lever)
        self.data.qfrc_applied[:] = 0.0
        self._write_userdata()

    def _write_userdata(self) -> None:
        ud = disturbance_userdata(self._scenario or scenarios.Scenario(), self._lever)
        self.data.userdata[:N_USERDATA] = ud  # mj_resetData zeroes it: written again at every step
        if self._scenario is not None:
            ensure_installed()

    def cart_position(self) -> float:
        return float(self.named.data.qpos["slider"][0])

    def cart_velocity(self) -> float:
        return float(self.named.data.qvel["slider"][0])

    def pole_angle(self) -> float:
        """θ from upright, positive towards +y (the twin's hinge sign is +1)."""
        return float(self.named.data.qpos["hinge"][0])

    def pole_angular_velocity(self) -> float:
        return float(self.named.data.qvel["hinge"][0])

    def pole_angle_cosine(self) -> float:
        return math.cos(self.pole_angle())

    def pole_angle_sine(self) -> float:
        return math.sin(self.pole_angle())

    def force(self) -> float:
        """The force [N] currently applied by the motor (``ctrl``, gear 1)."""
        return float(self.data.ctrl[0])

    def state(self) -> State:  # type: ignore[override]  (dm_control's state() is the flat qpos/qvel/act)
        """``(y, y_dot, theta, theta_dot)`` in nnsmc's convention."""
        q, v = self.data.qpos, self.data.qvel
        return (float(q[0]), float(v[0]), float(q[1]), float(v[1]))

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps; disturbed, each at ``time = k dt`` with the scenario in userdata."""
        if self._scenario is None:
            super().step(nstep)
            return
        self._write_userdata()
        dt = float(self.model.opt.timestep)
        for _ in range(nstep):
            self.data.time = round(self.data.time / dt) * dt  # k dt: the stages of the analytic plant
            super().step(1)


class CartPoleTask(base.Task):
    """Balance the twin at ``yd`` under one of the paper's scenarios (module docstring).

    Parameters
    ----------
    scenario : {"none", "matched", "unmatched"}
    yd : float
        Target cart position [m] (the paper's 2 m).
    u_ref : float
        Force scale of the control reward [N].
    spread : (float, float)
        Half-widths of the uniform draws added to the start's ``y`` [m] and ``theta`` [rad].
    random : int, numpy.random.RandomState or None
        The task's own randomness (dm_control's convention).
    """

    X0 = (0.0, 0.0, 0.1, 0.0)  # the paper's start

    def __init__(self, scenario: str = "none", yd: float = 2.0, u_ref: float = 42.8,
                 spread: tuple[float, float] = (0.05, 0.02), random: Any = None) -> None:
        self.scenario = scenarios.scenario(scenario)
        self.yd = float(yd)
        self.u_ref = float(u_ref)
        self.spread = (float(spread[0]), float(spread[1]))
        super().__init__(random=random)

    def initialize_episode(self, physics: Physics) -> None:
        y0, yv0, th0, thv0 = self.X0
        y = y0 + self.random.uniform(-self.spread[0], self.spread[0])
        th = th0 + self.random.uniform(-self.spread[1], self.spread[1])
        physics.data.qpos[:] = (y, th)
        physics.data.qvel[:] = (yv0, thv0)
        physics.data.ctrl[:] = 0.0
        physics.set_disturbance(self.scenario, self._lever(physics))
        super().initialize_episode(physics)

    @staticmethod
    def _lever(physics: Physics) -> float:
        """Hinge-to-bob distance of the twin (the push-on-bob lever, as in the MuJoCo plant)."""
        return float(physics.named.model.geom_pos["bob"][2])

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        obs = collections.OrderedDict()
        obs["position"] = np.array([physics.cart_position(), physics.pole_angle_cosine(), physics.pole_angle_sine()])
        obs["velocity"] = np.array([physics.cart_velocity(), physics.pole_angular_velocity()])
        return obs

    def get_reward(self, physics: Physics) -> float:
        return balance_reward(physics.cart_position(), physics.pole_angle(), physics.force(), self.yd, self.u_ref)

    def get_termination(self, physics: Physics) -> float | None:
        if abs(physics.pole_angle()) > FALL_ANGLE or not np.all(np.isfinite(physics.data.qpos)):
            return 0.0  # discount 0: the pole fell
        return None


def load(scenario: str = "none", *, mass_scale: float = 1.0, yd: float = 2.0, time_limit: float = TIME_LIMIT,
         control_timestep: float = CONTROL_DT, random: Any = None, nominal: CartPoleParams | None = None,
         spread: tuple[float, float] = (0.05, 0.02)) -> Any:
    """The environment: the twin with ``nominal.scaled(mass_scale)``, a :class:`CartPoleTask` for ``scenario``.

    Parameters
    ----------
    scenario : {"none", "matched", "unmatched"}
    mass_scale : float
        True masses = nominal ones times this (the paper's 0.8 and 1.2).
    yd : float
        Target position [m].
    time_limit : float
        Episode length [s].
    control_timestep : float
        Control step [s]; must be an integer multiple of the 1 ms physics step.
    random : int or RandomState, optional
        The task's seed.
    nominal : CartPoleParams, optional
        The nominal plant (default: the paper's).
    spread : (float, float)
        Random spread of the start's ``y`` and ``theta`` (``(0, 0)``: exactly the paper's start).
    """
    if scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    nominal = nominal or CartPoleParams()
    true = nominal.scaled(mass_scale)
    model = build_model(true, PHYSICS_DT, yd)
    physics = Physics.from_model(dm_mujoco.wrapper.MjModel(model))
    u_ref = force_reference(true.M, true.m, true.g)
    task = CartPoleTask(scenario, yd=yd, u_ref=u_ref, spread=spread, random=random)
    try:
        return control.Environment(physics, task, time_limit=time_limit, control_timestep=control_timestep)
    except ValueError as exc:  # dm_control: control step not a multiple of the physics step
        physics.free()
        raise InputError(f"control_timestep = {control_timestep!r}: {exc}") from None


@dataclass
class EpisodeResult:
    controller: str
    episode_return: float
    steps: int
    terminated: bool
    theta_max: float
    y_final: float
    states: np.ndarray  # (steps + 1, 4)
    forces: np.ndarray  # (steps,)
    rewards: np.ndarray  # (steps,)


def run_controller(env: Any, controller: str, sets: dict[str, Any] | None = None,
                   nominal: CartPoleParams | None = None) -> EpisodeResult:
    """One episode of ``env`` driven by the nnsmc controller ``controller`` on the *nominal* plant.

    The controller runs at ``env.control_timestep()`` with the task's ``yd``,
    its default design for ``nominal`` (the paper's plant unless given) and
    ``sets`` (``--set``-style overrides) applied last; it reads
    ``physics.state()`` and its force is the action.
    """
    from .config import resolve
    from .runner import make_controller

    dt = float(env.control_timestep())
    nominal = nominal or CartPoleParams()
    plant_sets = {k: repr(float(v)) for k, v in nominal.as_dict().items()}
    cfg = resolve(controller=controller, run_values={"dt": dt, "duration": dt, "yd": env.task.yd},
                  sets={**plant_sets, **dict(sets or {})})
    ctrl = make_controller(cfg)
    ctrl.reset()
    ts = env.reset()
    physics = env.physics
    states, forces, rs = [physics.state()], [], []
    k = 0
    action = np.zeros(1)
    terminated = False
    while not ts.last():
        u = ctrl(k * dt, physics.state())
        action[0] = u
        ts = env.step(action)
        forces.append(u)
        rs.append(float(ts.reward))
        states.append(physics.state())
        k += 1
        if ts.last() and ts.discount == 0.0:
            terminated = True
    x = np.array(states)
    return EpisodeResult(controller=controller, episode_return=float(np.sum(rs)), steps=k, terminated=terminated,
                         theta_max=float(np.max(np.abs(x[:, 2]))), y_final=float(x[-1, 0]), states=x,
                         forces=np.array(forces), rewards=np.array(rs))
