"""The underactuated family: every system nnsmc runs, behind one interface.

A system is a two-degree-of-freedom, single-input mechanism in the paper's
coordinates ``x = (x1, x2, x3, x4)``: the actuated coordinate, its rate, the
passive coordinate, its rate, with ``x2_dot = f1 + b1 u`` and ``x4_dot = f2 + b2 u``
(eq. 2), so the paper's hierarchical surface, its laws and its scenarios apply to
each alike.  Each system's module (``cartpole``, ``crane``, ``furuta``,
``pendubot``, ``acrobot``) declares its coordinates and units, its parameters
with their sources, its constants for the compiled dynamics
(:func:`nnsmc.kernels.system_terms`), its mass matrix and energy, and how its
parameters enter its MJCF twin under ``models/``.  The table :data:`SYSTEMS`
adds what a run needs: the start, the target and the task.  Nothing outside
this package asks which system it is running.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Sequence

import numpy as np

from .. import kernels
from ..errors import InputError
from ..model import AccelFn, State

MODELS_DIR = Path(__file__).resolve().parents[3] / "models"


@dataclass(frozen=True)
class System:
    """One member of the family: its module (the physics) and its run's defaults.

    Parameters
    ----------
    name : str
        Name on the command line (``--system NAME``).
    module : str
        Module under :mod:`nnsmc.systems` with the system's interface.
    dynamics : int
        Which closed form of :func:`nnsmc.kernels.system_terms` its constants are for.
    x0 : tuple of float
        Default start ``(x1, x2, x3, x4)`` and its source.
    yd : float
        Default target of the actuated coordinate and its source.
    task : str
        What a run of it does.
    fixed_target : bool
        Only ``yd = 0`` is an equilibrium with ``u = 0`` (the two-link mechanisms: with the
        shoulder away from upright the upper link cannot balance at ``x3 = 0``).
    """

    name: str
    module: str
    dynamics: int
    x0: tuple[tuple[float, float, float, float], str]
    yd: tuple[float, str]
    task: str
    equilibrium: str = "x = 0, u = 0"
    fixed_target: bool = False
    at: str = "upright"  # where the equilibrium is, in words ("the zero dynamics are stable at ...")
    on_rail: bool = False
    sway: bool = False  # its passive coordinate is a load's sway (the family report gives the residual sway)  # a cart on a rail (slide joint "slider", hinge "hinge"): rail friction, end stops
    run_defaults: dict[str, tuple[Any, str]] = field(default_factory=dict)

    @property
    def default_design(self) -> str:
        """``default`` where the controllers' own designs apply (the cart-pendulum), else ``auto``."""
        return "default" if getattr(self.mod, "NATIVE_DESIGNS", False) else "auto"

    @property
    def scenario_scale(self) -> tuple[float, float]:
        """Factors on the paper's disturbance terms (actuated channel, passive channel).

        The paper's terms are accelerations sized for its cart-pendulum, whose passive
        coordinate has the rate ``omega_cp = sqrt(g/L)`` (:func:`nnsmc.placement.system_rate`);
        on a system of rate ``omega`` (at its default parameters) each term is multiplied by
        ``(omega / omega_cp)^2``, so a scenario is the same fraction of the system's own
        gravitational acceleration scale (1 for the cart-pendulum; docs/systems/README.md).
        """
        f = _rate_squared(self.name) / _rate_squared(DEFAULT)
        return (f, f)

    def scenario_preset(self, name: str) -> dict[str, tuple[Any, str]]:
        """The paper's scenario ``name`` (:data:`nnsmc.scenarios.PRESETS`) for this system.

        The terms on the actuated channel (``d1``, ``fu1_gain``) are multiplied by
        ``scenario_scale[0]``, those on the passive one (``d2_amp``, ``fu2_gain``) by
        ``scenario_scale[1]`` (source ``chosen`` when a factor is not 1).
        """
        from ..scenarios import PRESETS

        factor = {"d1": self.scenario_scale[0], "fu1_gain": self.scenario_scale[0],
                  "d2_amp": self.scenario_scale[1], "fu2_gain": self.scenario_scale[1]}
        out = {}
        for key, value in PRESETS[name].items():
            f = factor.get(key, 1.0)
            out[key] = (value * f, "paper") if f == 1.0 else (round(value * f, 9), "chosen")
        return out

    @property
    def mod(self) -> ModuleType:
        return importlib.import_module(f"{__name__}.{self.module}")

    # --- the module's declarations ------------------------------------------------
    @property
    def coordinates(self) -> tuple[tuple[str, str], ...]:
        """``((name, unit), ...)`` of ``x1 .. x4``."""
        return tuple(self.mod.COORDINATES)

    @property
    def coordinate_names(self) -> tuple[str, str, str, str]:
        return tuple(c[0] for c in self.coordinates)  # type: ignore[return-value]

    @property
    def input(self) -> tuple[str, str]:
        return tuple(self.mod.INPUT)  # type: ignore[return-value]

    @property
    def params(self) -> dict[str, Any]:
        """The parameter declarations (:class:`nnsmc.params.Param`)."""
        return self.mod.PARAMS

    @property
    def params_class(self) -> type:
        return self.mod.Params

    @property
    def mass_names(self) -> tuple[str, ...]:
        return tuple(self.mod.MASS_NAMES)

    @property
    def u_max(self) -> float | None:
        return self.mod.U_MAX

    @property
    def qpos(self) -> tuple[int, int]:
        """qpos/qvel addresses of the actuated and the passive joint in the twin."""
        return tuple(self.mod.QPOS)  # type: ignore[return-value]

    @property
    def model_path(self) -> Path:
        return MODELS_DIR / self.mod.MODEL_FILE

    @property
    def pushes(self) -> bool:
        """Whether the push fault is defined (a horizontal force on the cart or the bob)."""
        return hasattr(self.mod, "push_constants")

    # --- the physics ----------------------------------------------------------------------
    def nominal(self, **values: Any) -> Any:
        """The parameters with the declared defaults, ``values`` replacing some."""
        base = {k: decl.default for k, decl in self.params.items()}
        base.update(values)
        return self.params_class(**base)

    def constants(self, p: Any) -> np.ndarray:
        """The nominal plant as the compiled laws take it (``pc``: 5 constants and the kind)."""
        pc = np.zeros(kernels.N_PC)
        pc[:5] = self.mod.constants(p)
        pc[kernels.PC_KIND] = self.dynamics
        return pc

    def terms(self, p: Any, x: Sequence[float]) -> tuple[float, float, float, float]:
        """``(f1, f2, b1, b2)`` at ``x``, by the compiled dynamics every plant and law uses."""
        y, v, th, w = (float(q) for q in x)
        k = self.mod.constants(p)
        f1, f2, b1, q = kernels.system_terms(self.dynamics, *k, y, v, th, w, math.sin(th), math.cos(th))
        return f1, f2, b1, -q

    def derivative(self, p: Any, x: Sequence[float], u: float) -> np.ndarray:
        f1, f2, b1, b2 = self.terms(p, x)
        return np.array([x[1], f1 + b1 * u, x[3], f2 + b2 * u])

    def linearise(self, p: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` at the equilibrium ``x = 0, u = 0``: the module's closed form if it has one,
        else central differences of :meth:`terms` (:func:`nnsmc.placement.linearise_numeric`)."""
        closed = getattr(self.mod, "linearise", None)
        if closed is not None:
            return closed(p)
        from ..placement import linearise_numeric

        return linearise_numeric(lambda *x: self.terms(p, x))

    def mass_matrix(self, p: Any, x: Sequence[float]) -> np.ndarray:
        return np.asarray(self.mod.mass_matrix(p, x), dtype=float)

    def energy(self, p: Any, x: Sequence[float]) -> float:
        return float(self.mod.energy(p, x))

    def push_constants(self, p: Any) -> tuple[float, float]:
        return self.mod.push_constants(p)

    def apply_params(self, spec: Any, p: Any) -> None:
        self.mod.apply_params(spec, p)

    # --- what the harness adds per system --------------------------------------------
    @property
    def sine_amplitude(self) -> float:
        """The open-loop sine's amplitude: the module's (the paper's 5 N on the cart-pendulum), else a
        fifth of the actuator limit (5 in the input's unit without one)."""
        own = getattr(self.mod, "SINE_AMPLITUDE", None)
        if own is not None:
            return float(own)
        return 5.0 if self.u_max is None else round(0.2 * self.u_max, 6)

    @property
    def nominal_name(self) -> str:
        """What its nominal parameters are called in reports: ``paper`` for the paper's cart-pendulum, else ``default``."""
        return getattr(self.mod, "NOMINAL_NAME", "default")

    @property
    def check_params(self) -> dict[str, dict[str, float]]:
        """Parameter sets the cross-check's dynamics check adds to the nominal and x1.2 ones (name: values)."""
        return dict(getattr(self.mod, "CHECK_PARAMS", {}))

    @property
    def own_identification(self) -> bool:
        """An MJCF of it is identified into the cart-pendulum's own record (:mod:`nnsmc.plants.identify`)
        rather than the family's (:mod:`nnsmc.plants.identify_family`)."""
        return bool(getattr(self.mod, "OWN_IDENTIFICATION", False))

    def as_json(self) -> dict[str, Any]:
        """What ``nnsmc systems --json`` prints of it."""
        eq_x = [0.0, 0.0, 0.0, 0.0]
        return {
            "name": self.name,
            "summary": self.mod.SUMMARY if hasattr(self.mod, "SUMMARY") else self.task,
            "task": self.task,
            "coordinates": [{"name": n, "unit": u} for n, u in self.coordinates],
            "input": {"name": self.input[0], "unit": self.input[1]},
            "parameters": {k: {"default": d.default, "source": d.source, "doc": d.doc} for k, d in self.params.items()},
            "mass_scaled": list(self.mass_names),
            "equilibrium": {"x": eq_x, "u": 0.0, "meaning": self.equilibrium},
            "default_start": {"x0": list(self.x0[0]), "source": self.x0[1]},
            "default_target": {"yd": self.yd[0], "source": self.yd[1]},
            "u_max": self.u_max,
            "scenario_scale": {"actuated": self.scenario_scale[0], "passive": self.scenario_scale[1]},
            "model": f"models/{self.mod.MODEL_FILE}",
        }


SYSTEMS: dict[str, System] = {
    s.name: s for s in (
        System("cartpole", "cartpole", kernels.DYN_CARTPOLE, ((0.0, 0.0, 0.1, 0.0), "paper"), (2.0, "paper"),
               "balance the pendulum upright and bring the cart to yd (the paper's case study)",
               equilibrium="pendulum upright, cart at rest", on_rail=True),
        System("crane", "crane", kernels.DYN_CARTPOLE, ((0.0, 0.0, 0.0, 0.0), "chosen"), (1.0, "chosen"),
               "carry the load from rest at y = 0 to y = yd with little sway",
               equilibrium="load hanging straight down, trolley at rest", at="the hanging equilibrium",
               on_rail=True, sway=True),
        System("furuta", "furuta", kernels.DYN_FURUTA, ((0.0, 0.0, 0.1, 0.0), "chosen"), (0.5, "chosen"),
               "balance the pendulum upright and turn the arm to the angle yd",
               equilibrium="pendulum upright, arm at rest (any arm angle)"),
        System("pendubot", "pendubot", kernels.DYN_PENDUBOT, ((0.0, 0.0, 0.1, 0.0), "chosen"), (0.0, "chosen"),
               "balance both links upright (the shoulder actuated)",
               equilibrium="both links upright", fixed_target=True),
        # from q1 = 0.05 rad iansmc, nnsmc and stsmc swing the elbow past |q2| = 2.18 rad, where the auto
        # surface's g_S changes sign (nnsmc check-surface --system acrobot), and diverge; from 0.02 rad every
        # controller balances (tests/test_family.py)
        System("acrobot", "acrobot", kernels.DYN_ACROBOT, ((0.0, 0.0, 0.02, 0.0), "chosen"), (0.0, "chosen"),
               "balance both links upright (the elbow actuated)",
               equilibrium="both links upright", fixed_target=True),
    )
}
DEFAULT = "cartpole"


_RATES: dict[str, float] = {}


def _rate_squared(name: str) -> float:
    """``omega^2`` of :func:`nnsmc.placement.system_rate` for the system's default parameters."""
    if name not in _RATES:
        from ..placement import system_rate

        s = SYSTEMS[name]
        _RATES[name] = system_rate(*s.linearise(s.nominal()))[0] ** 2
    return _RATES[name]


def get(name: str) -> System:
    """The system called ``name`` (one-line error for an unknown one)."""
    if not isinstance(name, str) or name not in SYSTEMS:
        raise InputError(f"unknown system {name!r}; known: {', '.join(SYSTEMS)}")
    return SYSTEMS[name]


def of(params: Any) -> System:
    """The system whose parameter class ``params`` is an instance of."""
    for s in SYSTEMS.values():
        if isinstance(params, s.params_class):
            return s
    raise InputError(f"{type(params).__name__} is not the parameters of a known system; known: {', '.join(SYSTEMS)}")


# --- eq. 14 on Python floats, for any system: the integrator comparison's Euler and the tests' references
def derivative(p: Any, x: State, u: float, a_y: float = 0.0, a_theta: float = 0.0) -> State:
    """``dx/dt`` of eq. 14: eq. 2 plus the accelerations ``a_y`` on ẍ2 and ``a_theta`` on ẍ4
    (any system of this package; its compiled terms)."""
    f1, f2, b1, b2 = of(p).terms(p, x)
    return (x[1], f1 + b1 * u + a_y, x[3], f2 + b2 * u + a_theta)


def euler_step(p: Any, x: State, u: float, t: float, dt: float, accel: AccelFn | None = None) -> State:
    """One explicit Euler step of eq. 14 (for the integrator comparison only)."""
    a = accel(t, *x) if accel is not None else (0.0, 0.0)
    k = derivative(p, x, u, *a)
    return (x[0] + dt * k[0], x[1] + dt * k[1], x[2] + dt * k[2], x[3] + dt * k[3])
