"""Resolve a run's parameters from defaults, a TOML file, CLI flags and ``--set``.

Precedence, last wins: declared defaults (``paper``/``chosen``), then the named
design's values, then the TOML file, then explicit command-line flags, then
``--set KEY=VALUE`` pairs.  Everything a user supplied is marked ``user``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import scenarios, systems
from .controllers import controller_class
from .designs import design_entries, design_names
from .errors import InputError
from .faults import FAULT_NAMES, Faults
from .params import MUJOCO_PARAMS, RUN_PARAMS, UNMODELLED_NAMES, Param, parse_vector
from .plants import PLANT_NAMES

SCENARIO_PARAMS: dict[str, Param] = {
    "d1": Param(0.0, "paper", "constant acceleration added to y_ddot [m/s^2] (matched: 0.2)"),
    "d2_amp": Param(0.0, "paper", "amplitude of the acceleration added to theta_ddot [rad/s^2] (matched: 0.7)"),
    "d2_omega": Param(math.pi / 12, "paper", "angular frequency of d2 [rad/s] (pi/12)"),
    "d2_phase": Param(0.0, "chosen", "phase of d2 [rad]; the paper's d2 has none"),
    "fu1_gain": Param(0.0, "paper", "gain of dfu1 = gain x1 cos x1 on y_ddot (unmatched: 0.22)"),
    "fu2_gain": Param(0.0, "paper", "gain of dfu2 = gain x3 cos x2 on theta_ddot (unmatched: 1.2)"),
    # Faults (not in the paper; the paper names actuator failure as a cause of underactuation).
    "push_force": Param(0.0, "chosen", "horizontal push [N] on the cart or the bob (0: none)"),
    "push_time": Param(0.0, "chosen", "start of the push [s]", check="nonneg"),
    "push_duration": Param(0.05, "chosen", "length of the push [s]", check="positive"),
    "push_at": Param("cart", "chosen", "where the push acts", kind="str", choices=("cart", "bob")),
    "noise_y": Param(0.0, "chosen", "standard deviation of the noise on the measured y [m]", check="nonneg"),
    "noise_ydot": Param(0.0, "chosen", "standard deviation of the noise on the measured y_dot [m/s]", check="nonneg"),
    "noise_theta": Param(0.0, "chosen", "standard deviation of the noise on the measured theta [rad]", check="nonneg"),
    "noise_thetadot": Param(0.0, "chosen", "standard deviation of the noise on the measured theta_dot [rad/s]", check="nonneg"),
    "delay": Param(0.0, "chosen", "measurement delay [s], an integer multiple of dt", check="nonneg"),
    "gain": Param(1.0, "chosen", "actuator gain from fault_time on (a loss is < 1)"),
    "force_limit": Param(None, "chosen", "actuator force limit [N] from fault_time on; none = unlimited", check="positive", optional=True),
    "fault_time": Param(0.0, "chosen", "time [s] from which the actuator faults act", check="nonneg"),
}

# Keys a TOML config may hold at top level besides [params].
TOML_KEYS = ("system", "plant", "controller", "scenario", "design", "x0", "params") + tuple(RUN_PARAMS)


@dataclass
class Value:
    value: Any
    source: str

    def as_json(self) -> dict[str, Any]:
        v = list(self.value) if isinstance(self.value, tuple) else self.value
        return {"value": v, "source": self.source}


@dataclass
class RunConfig:
    """Every resolved parameter of one run, with its source."""

    plant: str
    controller: str
    scenario: str
    design: str
    run: dict[str, Value] = field(default_factory=dict)
    nominal: dict[str, Value] = field(default_factory=dict)
    disturbance: dict[str, Value] = field(default_factory=dict)
    gains: dict[str, Value] = field(default_factory=dict)
    # MuJoCo plant: another MJCF (``model``), unmodelled dynamics (MUJOCO_PARAMS).
    mujoco: dict[str, Value] = field(default_factory=dict)
    # nnsmc.plants.identify.Identification of ``model`` (None for the twin).
    identification: Any = None
    system: str = systems.DEFAULT

    # --- derived objects -------------------------------------------------------
    @property
    def system_obj(self) -> systems.System:
        return systems.get(self.system)

    def nominal_params(self) -> Any:
        """The nominal plant (:class:`nnsmc.model.CartPoleParams`, or the system's parameters)."""
        return self.system_obj.params_class(**{k: v.value for k, v in self.nominal.items()})

    def true_params(self) -> Any:
        """The simulated plant: the nominal one (or, for ``model``, the identified one) times ``mass_scale``."""
        base = self.identification.params if self.identification is not None else self.nominal_params()
        return base.scaled(self.run["mass_scale"].value)

    def mujoco_values(self) -> dict[str, Any]:
        """``{name: value}`` of the MuJoCo plant's parameters (MUJOCO_PARAMS)."""
        return {k: v.value for k, v in self.mujoco.items()}

    def scenario_obj(self) -> scenarios.Scenario:
        return scenarios.Scenario(name=self.scenario, **{k: v.value for k, v in self.disturbance.items()
                                                         if k in scenarios.PARAM_NAMES})

    def faults_obj(self) -> Faults:
        return Faults(**{k: v.value for k, v in self.disturbance.items() if k in FAULT_NAMES})

    @property
    def control_period(self) -> float:
        cp = self.run["control_period"].value
        return self.run["dt"].value if cp is None else cp

    @property
    def control_every(self) -> int:
        return int(round(self.control_period / self.run["dt"].value))

    def controller_params(self) -> dict[str, Any]:
        return {k: v.value for k, v in self.gains.items()}

    @property
    def n_steps(self) -> int:
        return steps_for(self.run["duration"].value, self.run["dt"].value)

    def as_json(self) -> dict[str, Any]:
        return {
            "system": self.system,
            "plant": self.plant,
            "controller": self.controller,
            "scenario": self.scenario,
            "design": self.design,
            "run": {k: v.as_json() for k, v in self.run.items()},
            "nominal_plant": {k: v.as_json() for k, v in self.nominal.items()},
            "true_plant": {
                "note": (f"nominal plant with {', '.join(self.system_obj.mass_names)} times mass_scale; "
                         "controllers only know the nominal one" if self.identification is None else
                         f"the identified MJCF model with {', '.join(self.system_obj.mass_names)} times mass_scale "
                         "(--set changes only the nominal plant); controllers only know the nominal one"),
                **{k: v for k, v in self.true_params().as_dict().items()},
            },
            "scenario_params": {k: v.as_json() for k, v in self.disturbance.items()},
            "controller_params": {k: v.as_json() for k, v in self.gains.items()},
            **self._mujoco_json(),
        }

    def _mujoco_json(self) -> dict[str, Any]:
        if not self.mujoco:
            return {}
        out: dict[str, Any] = {"mujoco_plant": {k: v.as_json() for k, v in self.mujoco.items()}}
        ident = self.identification
        if ident is not None:
            out["identified_model"] = {
                "note": (f"nominal {', '.join(self.system_obj.params)} identified from the MJCF (source 'identified' "
                         "unless --set); the nominal model ignores the joint damping reported here (docs/beyond.md)"),
                **ident.as_dict(),
            }
        return out


MAX_STEPS = 10**9  # a run longer than this is a typo, not a simulation


def steps_for(duration: float, dt: float) -> int:
    """Number of steps of ``dt`` in ``duration``; refuses a duration that is not a multiple."""
    ratio = duration / dt
    if not math.isfinite(ratio) or ratio > MAX_STEPS:
        raise InputError(f"duration = {duration!r} at dt = {dt!r} is {ratio:.3g} steps; at most {MAX_STEPS:.0e} are allowed")
    n = round(ratio)
    if n < 1:
        raise InputError(f"duration = {duration!r} is shorter than one step of dt = {dt!r}")
    if abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise InputError(f"duration = {duration!r} is not an integer multiple of dt = {dt!r}")
    return int(n)


def load_toml(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """Parse the TOML file ``path`` (a ``what``: config file, spec file) with one-line errors."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {path} is a directory: give the path of a .toml file")
    if not path.is_file():
        raise InputError(f"{what} not found: {path}")
    try:
        # utf-8-sig: a byte-order mark (some Windows editors write one) is not TOML, and not the user's error
        return tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what} {path} is not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{what} {path} is not UTF-8 text") from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Load a TOML config file, with a one-line error for a missing or broken file."""
    data = load_toml(path)
    unknown = sorted(set(data) - set(TOML_KEYS))
    if unknown:
        raise InputError(f"config file {path}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(TOML_KEYS)}")
    if "params" in data and not isinstance(data["params"], dict):
        raise InputError(f"config file {path}: 'params' must be a table")
    return data


def parse_sets(pairs: list[str] | None) -> dict[str, str]:
    """``["K=V", ...]`` -> ``{K: V}`` with a clear error for a malformed pair."""
    out: dict[str, str] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        key = key.strip()
        if not sep or not key or not value.strip():
            raise InputError(f"--set {pair!r} is not allowed: write KEY=VALUE")
        out[key] = value.strip()
    return out


def resolve(
    *,
    system: str | None = None,
    plant: str | None = None,
    controller: str | None = None,
    scenario: str | None = None,
    design: str | None = None,
    x0: Any = None,
    run_values: dict[str, Any] | None = None,
    config_file: str | Path | None = None,
    sets: dict[str, Any] | None = None,
    force: bool = False,
) -> RunConfig:
    """Resolve every parameter of one run.

    Parameters
    ----------
    system : str, optional
        The system (:mod:`nnsmc.systems`; default ``cartpole``).
    plant, controller, scenario, design : str, optional
        Explicit choices (override the config file).
    x0 : str or sequence, optional
        Initial state ``x1, x2, x3, x4`` (for the cart-pendulum ``y, y_dot, theta, theta_dot``).
    run_values : dict, optional
        Explicit run parameters (``dt``, ``duration``, ``yd``, ``mass_scale``, ...).
    config_file : path, optional
        TOML file with top-level run keys and a ``[params]`` table.
    sets : dict, optional
        ``--set`` overrides by parameter name, applied last.
    force : bool
        Accept controller gains of the wrong sign (they must still be finite).
    """
    from collections.abc import Mapping

    for arg, value in (("sets", sets), ("run_values", run_values)):
        if value is not None and not isinstance(value, Mapping):
            raise TypeError(f"resolve({arg}=...) takes a mapping of parameter name -> value, "
                            f"not {type(value).__name__}")
    for arg, value in (("system", system), ("plant", plant), ("controller", controller), ("scenario", scenario),
                       ("design", design)):
        if value is not None and not isinstance(value, str):
            raise TypeError(f"resolve({arg}=...) takes a name (str), not {type(value).__name__}")
    toml = read_toml(config_file) if config_file is not None else {}
    file_params = dict(toml.get("params", {}))

    def pick(name: str, explicit: Any, default: str) -> tuple[str, str]:
        if explicit is not None:
            return explicit, "user"
        if name in toml:
            return str(toml[name]), "user"
        return default, "chosen"

    sys_name, _ = pick("system", system, systems.DEFAULT)
    sysm = systems.get(sys_name)
    plant_name, _ = pick("plant", plant, "analytic")
    if plant_name not in PLANT_NAMES:
        raise InputError(f"unknown plant {plant_name!r}; known: {', '.join(PLANT_NAMES)}")
    ctrl_name, _ = pick("controller", controller, "none")
    cls = controller_class(ctrl_name)
    only = getattr(cls, "SYSTEMS", None)
    if only is not None and sys_name not in only:
        raise InputError(f"controller {ctrl_name} is written for the {', '.join(only)} only, not the {sys_name}")
    scen_name, _ = pick("scenario", scenario, "none")
    if scen_name not in scenarios.PRESETS:
        raise InputError(f"unknown scenario {scen_name!r}; known: {', '.join(scenarios.PRESETS)}")
    design_name, _ = pick("design", design, sysm.default_design)
    known_designs = design_names(cls, sysm)
    if design_name not in known_designs:
        raise InputError(f"unknown design {design_name!r} for {ctrl_name} on the {sys_name}; "
                         f"known: {', '.join(known_designs)}")

    cfg = RunConfig(plant=plant_name, controller=ctrl_name, scenario=scen_name, design=design_name, system=sys_name)
    groups: dict[str, tuple[dict[str, Param], dict[str, Value]]] = {
        "run": (RUN_PARAMS, cfg.run),
        "plant": (sysm.params, cfg.nominal),
        "scenario": (SCENARIO_PARAMS, cfg.disturbance),
        "controller": (cls.PARAMS, cfg.gains),
        "mujoco": (MUJOCO_PARAMS, cfg.mujoco),
    }
    for decls, store in groups.values():
        for name, decl in decls.items():
            store[name] = Value(decl.default, decl.source)
    for name, (value, source) in sysm.scenario_preset(scen_name).items():
        cfg.disturbance[name] = Value(value, source)
    for name, (value, source) in design_entries(cls, sysm, design_name).items():
        cfg.gains[name] = Value(value, source)
    cfg.run["yd"] = Value(*sysm.yd)
    # A controller may change run defaults (the swing-up starts hanging, on a finite rail).
    hook = getattr(cls, "run_defaults_for", None)  # a controller whose run defaults depend on the system
    run_defaults = dict(hook(sys_name) if hook is not None else getattr(cls, "RUN_DEFAULTS", {}))
    x0_default = run_defaults.pop("x0", sysm.x0)
    for name, (value, source) in run_defaults.items():
        cfg.run[name] = Value(value, source)

    owner = {name: (decls, store) for decls, store in groups.values() for name in decls}

    def apply(name: str, raw: Any, where: str) -> None:
        if name not in owner:
            known = ", ".join(sorted(owner))
            raise InputError(f"unknown parameter {name!r} ({where}) for controller {ctrl_name}; known: {known}")
        decls, store = owner[name]
        relax = force and decls is cls.PARAMS
        store[name] = Value(decls[name].parse(name, raw, relax_sign=relax), "user")

    # x0 is a vector; handled apart from the scalar parameters.
    x0_value, x0_source = x0_default
    if "x0" in toml:
        x0_value, x0_source = parse_vector("x0", toml["x0"], 4), "user"
    for name, raw in {k: toml[k] for k in RUN_PARAMS if k in toml}.items():
        apply(name, raw, "config file")
    for name, raw in file_params.items():
        apply(name, raw, "config file")
    if x0 is not None:
        x0_value, x0_source = parse_vector("x0", x0, 4), "user"
    for name, raw in (run_values or {}).items():
        if raw is not None:
            apply(name, raw, "command line")
    for name, raw in (sets or {}).items():
        if name == "x0":
            x0_value, x0_source = parse_vector("x0", raw, 4), "user"
        else:
            apply(name, raw, "--set")
    cfg.run["x0"] = Value(tuple(x0_value), x0_source)

    _check_mujoco_params(cfg)
    if cfg.mujoco["model"].value is not None:
        _identify(cfg, cls)

    # Cross-parameter checks, done once here where the values enter.
    nominal = cfg.nominal_params()  # validates masses, lengths
    # Design values that depend on the nominal plant (e.g. alpha1 = 2/L²).
    for name, val in cfg.gains.items():
        if callable(val.value):
            try:
                value = float(val.value(nominal))
                cls.PARAMS[name].validate(name, value)
            except (ArithmeticError, ValueError) as exc:
                plant = ", ".join(f"{k}={v:g}" for k, v in nominal.as_dict().items())
                raise InputError(f"the {design_name} design of {ctrl_name} is undefined for the nominal plant "
                                 f"({plant}): {name} cannot be derived ({exc})") from None
            cfg.gains[name] = Value(value, val.source)
    dt = cfg.run["dt"].value
    steps_for(cfg.run["duration"].value, dt)
    for name, value in (("control_period", cfg.run["control_period"].value), ("delay", cfg.disturbance["delay"].value)):
        if value:
            ratio = value / dt
            if not ratio < 1e15 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise InputError(f"{name} = {value!r} is not allowed: it must be an integer multiple of dt = {dt!r}")
    if sysm.fixed_target and cfg.run["yd"].value != 0.0:
        raise InputError(f"yd = {cfg.run['yd'].value!r} is not allowed for the {sys_name}: only yd = 0 is an "
                         f"equilibrium ({sysm.equilibrium}) that u = 0 holds")
    if cfg.run["rail"].value is not None and not sysm.on_rail:
        raise InputError(f"rail = {cfg.run['rail'].value!r} is not allowed for the {sys_name}: it has no rail "
                         f"(theta_limit bounds its passive coordinate)")
    if cfg.disturbance["push_force"].value and not sysm.pushes:
        raise InputError(f"push_force is defined for a cart and a bob; the {sys_name} has neither")
    cfg.scenario_obj()  # validates the disturbance and push terms
    cfg.faults_obj()
    return cfg


def _check_mujoco_params(cfg: RunConfig) -> None:
    """The analytic plant refuses the unmodelled dynamics; joint names need a model file."""
    if cfg.plant != "mujoco":
        on = [k for k in UNMODELLED_NAMES if cfg.mujoco[k].value not in (None, 0.0)]
        if on:
            raise InputError(f"{', '.join(on)} need the MuJoCo plant (--plant mujoco): the analytic model has no "
                             "rail friction, hinge damping or end stops")
    if cfg.mujoco["model"].value is None:
        named = [k for k in ("slider", "hinge", "actuator") if cfg.mujoco[k].value is not None]
        if named:
            raise InputError(f"{', '.join(named)} name(s) a joint or actuator of an MJCF file: give the file with --model")


def _identify(cfg: RunConfig, cls: Any) -> None:
    """Identify ``model`` and make it the nominal plant (below ``--set``, TOML and flags).

    The identified ``M, m, L, g, J, l`` replace every nominal value the user did
    not give (source ``identified``), and so does the actuator's force limit for
    a controller that declares ``u_max``; designs that depend on the nominal
    plant are evaluated afterwards, for the identified one.
    """
    mj = cfg.mujoco
    names = (mj["slider"].value, mj["hinge"].value, mj["actuator"].value)
    from .plants.identify_family import identify_for_run  # imports mujoco: only for a model file

    ident = identify_for_run(mj["model"].value, cfg.system, *names)  # slider, hinge: the actuated, the passive joint
    cfg.identification = ident
    for name, value in ident.params.as_dict().items():
        if name in cfg.nominal and cfg.nominal[name].source != "user":
            cfg.nominal[name] = Value(float(value), "identified")
    if "u_max" in cls.PARAMS and ident.u_max is not None and cfg.gains["u_max"].source != "user":
        cfg.gains["u_max"] = Value(float(ident.u_max), "identified")
