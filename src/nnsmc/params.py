"""Parameter declarations: every tunable number in one place, with its source.

Each parameter is a :class:`Param` that knows its default, whether that
default comes from the ``paper`` or is ``chosen`` by nnsmc (with the reason),
and what values are allowed.  Values that enter from the command line, a TOML
file or the Python API are checked here, once, by :meth:`Param.parse`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError

SOURCES = ("paper", "chosen", "user")


def shown(raw: Any, limit: int = 80) -> str:
    """``repr(raw)`` for an error message, shortened when long (a 200 000-entry ``--x0`` is not echoed)."""
    text = repr(raw)
    if len(text) <= limit:
        return text
    return f"{text[:limit // 2]}... ({len(text)} characters)"


@dataclass(frozen=True)
class Param:
    """Declaration of one parameter.

    Parameters
    ----------
    default : object
        Default value (``None`` allowed where ``optional``).
    source : {"paper", "chosen"}
        Where the default comes from.
    doc : str
        Meaning and unit; for ``chosen`` defaults, also why.
    kind : {"float", "int", "str", "bool"}
    check : {"finite", "positive", "nonneg", "negative", "any"}
        Constraint on numeric values.
    choices : tuple of str
        Allowed values of a ``str`` parameter.
    optional : bool
        ``None`` (written ``none`` on the command line) is allowed.
    high : float, optional
        Largest value the code can run (inclusive): beyond it the memory or the time of a
        run is out of reach, so the value is bad input rather than a crash later.
    """

    default: Any
    source: str
    doc: str
    kind: str = "float"
    check: str = "finite"
    choices: tuple[str, ...] = ()
    optional: bool = False
    gain: bool = False  # a controller gain: --force accepts the wrong sign
    high: float | None = None

    def parse(self, name: str, raw: Any, relax_sign: bool = False) -> Any:
        """Convert ``raw`` (a string from the CLI or a TOML value) and validate it.

        ``relax_sign`` (``--force``) accepts a gain of the wrong sign; it must still be finite.
        """
        if raw is None or (isinstance(raw, str) and raw.strip().lower() in ("none", "null")):
            if self.optional:
                return None
            raise InputError(f"{name} = {shown(raw)} is not allowed: a value is required")
        if self.kind == "str":
            value = str(raw).strip()
            if self.choices and value not in self.choices:
                raise InputError(f"{name} = {value!r} is not allowed: choose one of {', '.join(self.choices)}")
            return value
        if self.kind == "bool":
            if isinstance(raw, bool):
                return raw
            text = str(raw).strip().lower()
            if text in ("1", "true", "yes", "on"):
                return True
            if text in ("0", "false", "no", "off"):
                return False
            raise InputError(f"{name} = {shown(raw)} is not allowed: it must be true or false")
        if isinstance(raw, bool):
            raise InputError(f"{name} = {shown(raw)} is not allowed: it must be a number")
        try:
            value = int(raw) if self.kind == "int" else float(raw)
        except OverflowError:  # int(inf), e.g. ``rbf_nodes = inf`` in TOML
            raise InputError(f"{name} = {shown(raw)} is not allowed: it must be finite") from None
        except (TypeError, ValueError):
            kind = "an integer" if self.kind == "int" else "a number"
            raise InputError(f"{name} = {shown(raw)} is not allowed: it must be {kind}") from None
        if self.kind == "int" and isinstance(raw, float) and raw != int(raw):
            raise InputError(f"{name} = {shown(raw)} is not allowed: it must be an integer")
        self.validate(name, value, relax_sign)
        return value

    def validate(self, name: str, value: Any, relax_sign: bool = False) -> None:
        if self.kind in ("str", "bool") or (value is None and self.optional):
            return
        if not math.isfinite(value):
            raise InputError(f"{name} = {value!r} is not allowed: it must be finite")
        if relax_sign and self.kind == "float":
            return
        rule = {
            "positive": (value > 0, "> 0"),
            "nonneg": (value >= 0, ">= 0"),
            "negative": (value < 0, "< 0"),
        }.get(self.check)
        if rule is not None and not rule[0]:
            raise InputError(f"{name} = {value!r} is not allowed: it must be {rule[1]}"
                             + (" (a gain of the wrong sign needs --force)" if self.gain else ""))
        if self.high is not None and value > self.high:
            raise InputError(f"{name} = {value!r} is not allowed: it must be <= {self.high:g}")


def parse_vector(name: str, raw: Any, length: int) -> tuple[float, ...]:
    """Parse ``"a,b,c,d"`` (or a TOML list) into ``length`` finite floats."""
    if isinstance(raw, np.ndarray):  # what Python users pass for a state
        raw = raw.tolist() if raw.ndim == 1 else raw
    items = raw.split(",") if isinstance(raw, str) else list(raw) if isinstance(raw, (list, tuple)) else None
    if items is None or len(items) != length:
        raise InputError(f"{name} = {shown(raw)} is not allowed: it must be {length} comma-separated numbers")
    out = []
    for item in items:
        try:
            v = float(item)
        except (TypeError, ValueError):
            raise InputError(f"{name} = {shown(raw)} is not allowed: {item!r} is not a number") from None
        if not math.isfinite(v):
            raise InputError(f"{name} = {shown(raw)} is not allowed: every entry must be finite")
        out.append(v)
    return tuple(out)


# --- the nominal cart-pendulum (section 6) ----------------------------------
PLANT_PARAMS: dict[str, Param] = {
    "M": Param(20.0, "paper", "cart mass M0 [kg]", check="positive"),
    "m": Param(1.8, "paper", "pendulum (bob) mass m0 [kg]", check="positive"),
    "L": Param(0.3, "paper", "pendulum length L0, hinge to bob [m]", check="positive"),
    "g": Param(9.81, "chosen", "gravity [m/s^2]; the paper gives none, 9.81 is the usual value", check="positive"),
    "J": Param(0.0, "paper", "pendulum inertia about its centre of mass [kg m^2]; 0 = the paper's point mass", check="nonneg"),
    "l": Param(None, "paper", "hinge to centre of mass [m]; none = L (the paper's point mass)", check="positive", optional=True),
}

# --- the run ------------------------------------------------------------------
RUN_PARAMS: dict[str, Param] = {
    "dt": Param(0.001, "chosen", "time step of the plant and the controller [s]; 1 ms resolves the pendulum (sqrt(g/L) ~ 6 rad/s) and matches MuJoCo's RK4 twin to 1e-7", check="positive"),
    "duration": Param(20.0, "chosen", "simulated time [s]; the paper's figures span about 20 s", check="positive"),
    "yd": Param(2.0, "paper", "target cart position [m] (section 6)"),
    "mass_scale": Param(1.0, "chosen", "true M and m are the nominal ones times this (0.8 and 1.2 are the paper's 20 % error)", check="positive"),
    "theta_limit": Param(math.pi / 2, "chosen", "|theta| [rad] beyond which a stabilising run has failed: the pendulum is below horizontal", check="positive"),
    "rail": Param(None, "chosen", "half-length of the rail [m]: a run whose cart reaches |y| > rail has failed; none = unlimited", check="positive", optional=True),
    "control_period": Param(None, "chosen", "control period [s], an integer multiple of dt; none = dt (the controller runs every step)", check="positive", optional=True),
    "seed": Param(0, "chosen", "seed of the run's only random generator (sensor noise)", kind="int", check="nonneg"),
}
X0_DEFAULT = (0.0, 0.0, 0.1, 0.0)  # paper, section 6

# --- the MuJoCo plant: another cart-pole MJCF, and dynamics the analytic model lacks -------
# All off (none) by default; the analytic plant refuses every one of them except ``model``,
# whose identified parameters it can simulate (docs/beyond.md).
UNMODELLED_NAMES = ("rail_friction", "hinge_damping", "end_stops")
MUJOCO_PARAMS: dict[str, Param] = {
    "model": Param(None, "chosen", "MJCF file of any cart-pole (one slide joint, one hinge, a motor on the slider): "
                   "identified, it gives the nominal plant and is the MuJoCo plant; none = the twin models/cartpole.xml",
                   kind="str", optional=True),
    "slider": Param(None, "chosen", "name of the slide joint of model; none = its only slide joint", kind="str", optional=True),
    "hinge": Param(None, "chosen", "name of the hinge of model; none = its only hinge", kind="str", optional=True),
    "actuator": Param(None, "chosen", "name of the motor on the slider of model; none = the only one", kind="str", optional=True),
    "rail_friction": Param(None, "chosen", "Coulomb friction of the rail [N]: frictionloss of the slide joint (MuJoCo "
                           "plant only); none = the model's own (0 in the twin)", check="nonneg", optional=True),
    "hinge_damping": Param(None, "chosen", "viscous damping of the hinge [N m s/rad] (MuJoCo plant only); none = the "
                           "model's own (0 in the twin)", check="nonneg", optional=True),
    "end_stops": Param(None, "chosen", "end stops the cart hits through MuJoCo contacts: its centre reaches "
                       "|y| = end_stops [m] when its face touches a stop (MuJoCo plant only); none = no stops",
                       check="positive", optional=True),
}

