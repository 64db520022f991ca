"""nnsmc's controllers on dm_control's own cartpole (``suite.load('cartpole', 'balance')``).

The suite's model is not nnsmc's twin: a 1 kg cart, a distributed 0.1 kg
capsule pole of 1 m, joint damping, RK4 at 10 ms, and a motor with gear 10
whose control is clipped to ``[-1, 1]`` (so ``|u| <= 10 N``).  Nothing is
hard-coded: :func:`episode` identifies the nominal parameters from
``physics.model`` (:func:`nnsmc.plants.identify.identify_model`), builds the
controller with them, ``yd = 0`` (the balance task's target is the centre of
the rail) and, for controllers that accept one, ``u_max`` = the actuator's
force limit; then each control step it reads ``qpos``/``qvel`` directly,
converts them to ``x = (y, y_dot, theta, theta_dot)`` with the identified hinge
sign, and converts the force to the action ``a = u / gear`` clipped to the
``ctrlrange``.  The controller runs at the environment's control period
(``env.control_timestep()``); no rendering, so no OpenGL context is created.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .config import RunConfig, Value, resolve
from .controllers import controller_class
from .errors import InputError, RunFailed

if TYPE_CHECKING:  # the module is imported by the CLI at start-up: mujoco only when an episode runs
    from .plants.identify import Identification

DOMAINS = {"cartpole": ("balance",)}
PLANT_KEYS = ("M", "m", "L", "g", "J", "l")


def _import_suite() -> Any:
    """``dm_control.suite``, imported without touching OpenGL.

    dm_control picks a rendering backend when it is first imported (GLFW by
    default, which warns without a display).  Nothing here renders, so the
    import runs with ``MUJOCO_GL=disable`` for dm_control only: mujoco is
    imported first with the environment as it is, and the variable is restored
    afterwards so that a later render in this process is not affected.
    """
    import mujoco  # noqa: F401  (reads MUJOCO_GL now, unchanged)

    if "dm_control._render" in sys.modules or os.environ.get("MUJOCO_GL"):
        from dm_control import suite
        return suite
    os.environ["MUJOCO_GL"] = "disable"
    try:
        from dm_control import suite
    finally:
        del os.environ["MUJOCO_GL"]
    return suite


def load_env(domain: str = "cartpole", task: str = "balance", seed: int | None = 0) -> Any:
    """``dm_control.suite.load(domain, task, task_kwargs={'random': seed})``."""
    if task not in DOMAINS.get(domain, ()):
        known = ", ".join(f"{d}/{t}" for d, ts in DOMAINS.items() for t in ts)
        raise InputError(f"unsupported dm_control task {domain}/{task}; supported: {known}")
    suite = _import_suite()
    return suite.load(domain, task, task_kwargs={"random": seed})


def dmc_config(controller: str, ident: Identification, dt: float, duration: float,
               sets: dict[str, Any] | None = None) -> RunConfig:
    """Resolve the controller's parameters for the identified plant.

    The identified ``M, m, L, g, J, l`` become the nominal plant (source
    ``identified``), so designs that are functions of the nominal plant (the
    default sliding surface, LQR's Bryson weights) are computed for it; ``u_max``
    is the actuator's force limit for controllers that declare it.  ``sets``
    (``--set KEY=VALUE``) override any of these, last.
    """
    sets = dict(sets or {})
    cls = controller_class(controller)
    ident_values: dict[str, Any] = {k: v for k, v in ident.params.as_dict().items() if k in PLANT_KEYS}
    if "u_max" in cls.PARAMS and ident.u_max is not None:
        ident_values["u_max"] = ident.u_max
    merged = {**{k: repr(float(v)) for k, v in ident_values.items()}, **sets}
    cfg = resolve(controller=controller, run_values={"dt": dt, "duration": duration, "yd": 0.0}, sets=merged)
    for key, value in ident_values.items():
        if key in sets:
            continue
        store = cfg.nominal if key in cfg.nominal else cfg.gains
        store[key] = Value(store[key].value, "identified")
    return cfg


@dataclass
class Episode:
    """Result of one dm_control episode."""

    controller: str
    seed: int | None
    episode_return: float
    steps: int
    saturated_fraction: float
    theta_max: float
    y_abs_max: float
    action_rms: float
    identification: Identification
    config: RunConfig

    def as_json(self) -> dict[str, Any]:
        return {
            "return": self.episode_return,
            "seed": self.seed,
            "controller": self.controller,
            "steps": self.steps,
            "saturated_fraction": self.saturated_fraction,
            "theta_max": self.theta_max,
            "y_abs_max": self.y_abs_max,
            "action_rms": self.action_rms,
            "identified": self.identification.as_dict(),
            "controller_params": {k: v.as_json() for k, v in self.config.gains.items()},
            "nominal_plant": {k: v.as_json() for k, v in self.config.nominal.items()},
        }


def episode(controller: str, seed: int | None = 0, sets: dict[str, Any] | None = None,
            domain: str = "cartpole", task: str = "balance") -> Episode:
    """Run one full episode of ``domain/task`` with an nnsmc controller.

    Parameters
    ----------
    controller : str
        A registered controller name.
    seed : int or None
        ``task_kwargs={'random': seed}``: the task's own initial-state randomness.
    sets : dict, optional
        ``--set`` overrides (controller or nominal-plant parameters).

    Returns
    -------
    Episode
    """
    from .plants.identify import identify_model
    from .runner import make_controller

    controller_class(controller)  # an unknown name fails before dm_control loads
    env = load_env(domain, task, seed)
    try:
        physics = env.physics
        dt = float(env.control_timestep())
        ratio = dt / float(physics.timestep())
        if abs(ratio - round(ratio)) > 1e-9:  # dm_control refuses this too; say it in our words
            raise InputError(f"control period {dt} is not a multiple of the physics step {physics.timestep()}")
        ident = identify_model(physics.model)
        # The episode length is only recorded in the config; dm_control ends the episode itself.
        step_limit = float(getattr(env, "_step_limit", 1.0))  # dm_control exposes no getter
        n_steps = int(round(step_limit / round(ratio))) if math.isfinite(step_limit) else 1
        cfg = dmc_config(controller, ident, dt, max(n_steps, 1) * dt, sets)
        ctrl = make_controller(cfg)
        ctrl.reset()
        limit = getattr(ctrl, "limit", None)
        timestep = env.reset()
        qpos, qvel = physics.data.qpos, physics.data.qvel
        total = 0.0
        k = 0
        clipped = 0
        th_max = y_max = a_sq = 0.0
        action = np.zeros(1)
        while not timestep.last():
            x = ident.state(qpos, qvel)
            th_max = max(th_max, abs(x[2]))
            y_max = max(y_max, abs(x[0]))
            u = ctrl(k * dt, x)
            if not math.isfinite(u):
                raise RunFailed(f"controller {controller} returned a non-finite force at step {k}")
            a = ident.ctrl(u)
            if a != u / ident.force_per_ctrl:
                clipped += 1
            action[0] = a
            a_sq += a * a
            timestep = env.step(action)
            total += float(timestep.reward)
            k += 1
        if limit is not None and limit.u_max is not None:
            clipped = max(clipped, limit.clipped)
        return Episode(
            controller=controller, seed=seed, episode_return=total, steps=k,
            saturated_fraction=clipped / k if k else 0.0,
            theta_max=th_max, y_abs_max=y_max, action_rms=math.sqrt(a_sq / k) if k else 0.0,
            identification=ident, config=cfg,
        )
    finally:
        env.physics.free()  # STYLE: release MuJoCo's structures now, not in a destructor at exit
