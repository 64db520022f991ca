"""``nnsmc/CartPendulum-v0``: the cart-pendulum of ``nnsmc run`` as a Gymnasium environment.

* **Configuration.**  Every option goes through :func:`nnsmc.resolve`, as ``nnsmc run``'s
  do: the plant (``analytic`` or ``mujoco``), the scenario, and any run, plant, scenario,
  fault or MuJoCo parameter by its name (``mass_scale=1.2``, ``noise_theta=0.01``,
  ``push_force=50``, ``model="other.xml"``, ...).  :attr:`CartPendulumEnv.config` keeps
  every value with its source; a bad name or value raises :class:`~nnsmc.errors.InputError`
  with one line.  The environment's own options are in :data:`ENV_PARAMS`.
* **The loop** is :func:`nnsmc.runner.simulate` on :func:`nnsmc.runner.make_plant`'s plant,
  with the agent in the controller's seat (:mod:`nnsmc.gym.episode`): the same plant
  step, disturbance injection, faults and stopping checks as ``nnsmc run``.  One
  ``step`` lasts ``control_period`` (chosen default 10 ms, dmc_env's control step:
  10 plant steps of 1 ms with the force held); ``duration`` must be a multiple of it.
* **Observation**: the state ``(y, y_dot, theta, theta_dot)`` in SI units (m, m/s,
  rad, rad/s) *as the controller measures it* (sensor noise and delay apply);
  ``info["state"]`` is the true state.
* **Action**: the force on the cart [N], a Box ``[-action_limit, action_limit]``;
  an action outside it is clipped (as MuJoCo clips ``ctrl`` to a ``ctrlrange``), then
  the actuator faults (gain, force limit) act on it as in ``nnsmc run``.
* **Reward**: dmc_env's, :func:`nnsmc.gym.reward.balance_reward` of the true state after
  the step and the (clipped) commanded force, in [0, 1] per step.
* **Termination**: ``simulate``'s own checks: ``|theta| > theta_limit`` (π/2, dmc_env's
  fall angle; off with ``terminate_on_fall=False``), ``|y| > rail`` when a rail is set,
  a non-finite state or force, a MuJoCo reset or warning.  ``info["reason"]`` says which.
  **Truncation**: ``duration`` reached (20 s by default, as ``nnsmc run``).
* **Reset** starts at ``x0`` (``nnsmc run``'s ``(0, 0, 0.1, 0)`` by default), plus
  ``U(-x0_spread, x0_spread)`` per component when ``x0_spread`` is not zero (the only
  draws reset makes).  The episode's generator ``np_random`` also draws the sensor noise;
  a first ``reset()`` without a seed seeds it with ``seed`` (0), so an environment with
  no randomisation asked repeats ``nnsmc run --set seed=...`` exactly.
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from .. import runner
from ..config import SCENARIO_PARAMS, RunConfig, Value, resolve
from ..controllers.limits import ForceLimit
from ..errors import InputError, NnsmcError
from ..params import MUJOCO_PARAMS, PLANT_PARAMS, RUN_PARAMS, Param, parse_vector
from ..report.video.settings import HEIGHT, WIDTH, RunRecord, VideoSettings
from .episode import AgentSeat, Episode
from .render import EnvRenderer, prepare_backend
from .reward import balance_reward, force_reference

ENV_ID = "nnsmc/CartPendulum-v0"
CONTROL_PERIOD = 0.01  # [s] chosen: dmc_env's control step (10 plant steps of 1 ms), 100 actions per second
CAMERA = "track"  # chosen: the twin's cart-following camera (an episode's path is not known in advance)

ENV_PARAMS: dict[str, Param] = {
    "action_limit": Param(None, "chosen", "bound of the action [N]; none = the actuator's limit of a model file "
                          "(ctrlrange x gear), else (M + m) g of the nominal plant (214 N for the paper's: "
                          "above the 202 N peak of every controller of the package on the paper's scenarios)",
                          check="positive", optional=True),
    "terminate_on_fall": Param(True, "chosen", "end the episode when |theta| > theta_limit (nnsmc run's rule "
                               "for stabilising controllers); false: only the other checks end it", kind="bool"),
}
# the names resolve() takes (the controller's gains excepted: the agent is the controller)
CONFIG_NAMES = tuple(RUN_PARAMS) + tuple(PLANT_PARAMS) + tuple(SCENARIO_PARAMS) + tuple(MUJOCO_PARAMS)
RESET_OPTIONS = ("x0",)


def _spread(raw: Any) -> tuple[float, ...]:
    spread = parse_vector("x0_spread", raw, 4) if raw is not None else (0.0, 0.0, 0.0, 0.0)
    if any(s < 0 for s in spread):
        raise InputError(f"x0_spread = {raw!r} is not allowed: every half-width must be >= 0")
    return spread


class CartPendulumEnv(gymnasium.Env):
    """The cart-pendulum of ``nnsmc run`` for a Gymnasium agent (module docstring).

    Parameters
    ----------
    plant : {"analytic", "mujoco"}, optional
        Default: the config file's, else analytic.
    scenario : {"none", "matched", "unmatched"}, optional
        Default: the config file's, else none.
    render_mode : {None, "rgb_array"}
    x0 : sequence of 4 floats, optional
        Initial state (default ``nnsmc run``'s).
    x0_spread : sequence of 4 floats, optional
        Half-widths of the uniform draws added to ``x0`` at each reset (default none).
    action_limit : float, optional
        Action bound [N] (:data:`ENV_PARAMS`).
    terminate_on_fall : bool, optional
        Hold the episode to ``theta_limit`` (default true).
    config_file : path, optional
        An ``nnsmc run --config`` TOML file: its plant and scenario apply unless ``plant`` or
        ``scenario`` is given; its controller is ignored, and controller gains in its
        ``[params]`` are refused (the agent is the controller).
    width, height, camera
        Size (the videos' defaults) and camera (:data:`CAMERA`) of the rendered frames.
    **params
        Any run, plant, scenario, fault or MuJoCo parameter of ``nnsmc run`` by name.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / CONTROL_PERIOD)}

    def __init__(self, plant: str | None = None, scenario: str | None = None, *, render_mode: str | None = None,
                 x0: Any = None, x0_spread: Any = None, action_limit: float | None = None,
                 terminate_on_fall: bool | None = None, config_file: Any = None, width: int = WIDTH,
                 height: int = HEIGHT, camera: str = CAMERA, **params: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(f"render_mode = {render_mode!r} is not allowed: choose rgb_array or none")
        unknown = sorted(set(params) - set(CONFIG_NAMES))
        if unknown:
            raise InputError(f"unknown option(s) {', '.join(unknown)} of {ENV_ID}; known: "
                             f"{', '.join(sorted(CONFIG_NAMES + tuple(ENV_PARAMS) + ('x0', 'x0_spread')))}")
        self.render_mode = render_mode
        self.config = self._resolve(plant, scenario, x0, config_file, params)
        cfg = self.config
        run = cfg.run
        self.n_steps = cfg.n_steps
        if self.n_steps % cfg.control_every:
            raise InputError(f"duration = {run['duration'].value!r} is not an integer multiple of "
                             f"control_period = {cfg.control_period!r}: every step of the environment lasts one period")
        # the environment's own options, with their sources (as_json)
        self.options: dict[str, Value] = {
            "terminate_on_fall": self._option("terminate_on_fall", terminate_on_fall),
            "x0_spread": Value(_spread(x0_spread), "user" if x0_spread is not None else "chosen"),
            "action_limit": self._action_limit(action_limit),
        }
        if camera == "wide":  # it frames a recorded run's whole path; an episode's is not known in advance
            raise InputError("camera = 'wide' is not allowed here: it frames a finished run; choose track, free "
                             "or a camera of the model")
        settings = VideoSettings(width=width, height=height, camera=camera)
        settings.check()  # bad sizes fail here, not at the first frame
        if render_mode is not None:
            prepare_backend()  # before make_plant imports mujoco: MUJOCO_GL is read once
        self.metadata = {**self.metadata, "render_fps": 1.0 / cfg.control_period}

        bound = self.options["action_limit"].value
        self.action_space = spaces.Box(-bound, bound, shape=(1,), dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)

        self._plant = runner.make_plant(cfg)
        self._seat = AgentSeat({}, cfg.nominal_params(), cfg.control_period, run["yd"].value,
                               stabilising=self.options["terminate_on_fall"].value)
        self._limit = ForceLimit(bound)
        true = cfg.true_params()
        self.u_ref = force_reference(true.M, true.m, true.g)  # as dmc_env: of the true plant
        self._yd = float(run["yd"].value)
        self._dt = float(run["dt"].value)
        self._simulate = functools.partial(
            runner.simulate, self._plant, n_steps=self.n_steps, dt=self._dt, yd=self._yd,
            theta_limit=run["theta_limit"].value, rail=run["rail"].value, control_every=cfg.control_every,
            faults=cfg.faults_obj())
        self._episode: Episode | None = None
        self._t = 0.0
        self._x: tuple[float, ...] = tuple(run["x0"].value)  # the true state now (render, reward)
        self._obs = np.array(self._x)
        self._u = 0.0
        self.last_result: runner.RunResult | None = None  # the trajectory of the last finished episode
        self._renderer: EnvRenderer | None = None
        if render_mode == "rgb_array":
            title = RunRecord((), np.zeros((0, 6)), {**cfg.as_json(), "controller": "agent"}).title()
            stops = cfg.mujoco["end_stops"].value if cfg.plant == "mujoco" else None
            self._renderer = EnvRenderer(true, self._yd, self._dt, title, self.u_ref, settings, stops)

    # --- configuration ---------------------------------------------------------------
    @staticmethod
    def _resolve(plant: str | None, scenario: str | None, x0: Any, config_file: Any, params: dict[str, Any]) -> RunConfig:
        """``resolve`` with the environment's default control period unless one is given."""
        run_values = {k: v for k, v in params.items() if k in RUN_PARAMS}
        sets = {k: v for k, v in params.items() if k not in RUN_PARAMS}
        kw = dict(plant=plant, controller="none", scenario=scenario, x0=x0, config_file=config_file, sets=sets)
        cfg = resolve(run_values=run_values, **kw)
        if cfg.run["control_period"].source != "user":
            cfg = resolve(run_values={**run_values, "control_period": CONTROL_PERIOD}, **kw)
            cfg.run["control_period"] = Value(CONTROL_PERIOD, "chosen")
        return cfg

    @staticmethod
    def _option(name: str, raw: Any) -> Value:
        """An option of :data:`ENV_PARAMS`: its default, or ``raw`` checked (source ``user``)."""
        decl = ENV_PARAMS[name]
        return Value(decl.default, decl.source) if raw is None else Value(decl.parse(name, raw), "user")

    def _action_limit(self, raw: Any) -> Value:
        if raw is not None:
            return self._option("action_limit", raw)
        ident = self.config.identification
        if ident is not None and ident.u_max is not None:
            return Value(float(ident.u_max), "identified")
        p = self.config.nominal_params()  # the agent, like a controller, is told the nominal plant only
        return Value((p.M + p.m) * p.g, "chosen")

    def as_json(self) -> dict[str, Any]:
        """Every resolved value with its source: ``nnsmc run``'s config and the environment's options."""
        return {**self.config.as_json(), "environment": {"id": ENV_ID, **{k: v.as_json() for k, v in self.options.items()}}}

    # --- Gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode at ``x0`` (``options={"x0": ...}`` for this episode), plus the spread's draws."""
        if seed is None and self._np_random is None:
            seed = self.config.run["seed"].value  # reproducible by default, as nnsmc run
        super().reset(seed=seed)
        self._end_episode()
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise InputError(f"unknown reset option(s) {', '.join(map(str, unknown))}; known: {', '.join(RESET_OPTIONS)}")
        x0 = np.array(parse_vector("x0", options["x0"], 4) if "x0" in options else self.config.run["x0"].value)
        spread = np.array(self.options["x0_spread"].value)
        if spread.any():  # no draw otherwise: the sensor noise then starts where nnsmc run's does
            x0 = x0 + self.np_random.uniform(-spread, spread)
        self._limit.reset()
        self._episode = Episode(functools.partial(self._simulate, x0=tuple(x0.tolist()), rng=self.np_random),
                                self._seat)
        first = self._episode.next()
        if first is None:
            result = self._finish()
            raise InputError(f"the initial state {tuple(x0.tolist())} ends the episode at t = 0: {result.reason}")
        t, xm = first
        self._t, self._x, self._u = t, self._plant.state(), 0.0
        self._obs = np.array(xm, dtype=np.float64)
        return self._obs.copy(), {"t": t, "state": np.array(self._x)}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold the force ``action`` [N] (clipped to the action space) for one control period."""
        episode = self._episode
        if episode is None or not episode.running:
            raise InputError("the episode has ended (or not begun): call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.size != 1:
            raise InputError(f"the action is one force [N], not {a.size} values")
        u = self._limit(float(a[0]))
        episode.act(u)
        nxt = episode.next()
        self._u = u
        reason = None
        if nxt is not None:
            t, xm = nxt
            self._t, self._x = t, self._plant.state()
            self._obs = np.array(xm, dtype=np.float64)
            reward = balance_reward(self._x[0], self._x[2], u, self._yd, self.u_ref)
            truncated = round(t / self._dt) >= self.n_steps
            if truncated:  # the last row: simulate computes its force, never applies it
                episode.act(u)
                if episode.next() is not None:
                    raise NnsmcError("the loop went on after its last step")
                self._finish()
            terminated = False
        else:
            result = self._finish()
            reason = result.reason
            terminated, truncated = reason is not None, reason is None
            last = result.data[-1]
            self._t = float(last[0])
            if np.isfinite(last[1:5]).all():  # the failing state itself (|theta| too large, off the rail)
                self._x = tuple(last[1:5].tolist())
                self._obs = np.array(last[1:5], dtype=np.float64)
                reward = balance_reward(self._x[0], self._x[2], u, self._yd, self.u_ref)
            else:  # nothing meaningful after a MuJoCo reset or a non-finite state: keep the last observation
                reward = 0.0
        info: dict[str, Any] = {"t": self._t, "state": np.array(self._x)}
        if reason is not None:
            info["reason"] = reason
        return self._obs.copy(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame (H, W, 3) uint8 as the videos draw it, or ``None`` without a render mode."""
        if self._renderer is None:
            return None
        x = self._x if np.isfinite(self._x).all() else self._obs
        return self._renderer.frame(self._t, tuple(x), self._u)

    def close(self) -> None:
        """End a running episode and free the renderer.  Safe to call twice."""
        self._end_episode()
        if self._renderer is not None:
            self._renderer.close()
        self._plant.close()
        super().close()

    # --- episodes ---------------------------------------------------------------------
    def _end_episode(self) -> None:
        if self._episode is not None:
            self._episode.stop()
            self._episode = None

    def _finish(self) -> runner.RunResult:
        """The finished episode's :class:`~nnsmc.runner.RunResult`, annotated as ``nnsmc run``'s, in :attr:`last_result`."""
        assert self._episode is not None
        result = self._episode.result
        if result is None:
            raise NnsmcError("the episode ended without a result")
        result.config = self.config
        self.last_result = runner.annotate(result, self._plant, self._seat)
        return result

    @property
    def clipped_steps(self) -> int:
        """Actions of this episode outside the action space (clipped)."""
        return self._limit.clipped


__all__ = ["CONTROL_PERIOD", "ENV_ID", "ENV_PARAMS", "CartPendulumEnv"]
