"""Analytic cart-pendulum model: the paper's eq. 1-3 (corrected) and eq. 14.

State ``x = [y, y_dot, theta, theta_dot]`` with ``theta`` measured from upright,
the bob at ``(y + l sin(theta), l cos(theta))`` (eq. 1 fixes this sign).

The paper's pendulum is a point mass ``m`` at distance ``L`` on a massless rod.
The functions here accept the general pendulum (centre of mass at ``l``,
inertia ``J`` about it); ``J = 0, l = L`` is the paper's case, for which

    f1 = (m L x4² sin x3 − m g sin x3 cos x3) / D
    f2 = ((M+m) g sin x3 − m L x4² sin x3 cos x3) / (L D)
    b1 = 1 / D,  b2 = −cos x3 / (L D),  D = M + m sin² x3

(docs/paper.md §2: the printed f1 lacks the square on x4 and f2 lacks sin x3).
:func:`terms` is the compiled :func:`nnsmc.kernels.terms`; the plants step
eq. 14 with :func:`nnsmc.kernels.rk4_step` (:mod:`nnsmc.plants.analytic`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

from .errors import InputError

State = tuple[float, float, float, float]
# (t, x) -> (acceleration added to y_ddot, acceleration added to theta_ddot)
AccelFn = Callable[[float, float, float, float, float], tuple[float, float]]


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_positive(name: str, value: float) -> None:
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise InputError(f"{name} = {value!r} is not allowed: it must be a finite number > 0")


@dataclass(frozen=True)
class CartPoleParams:
    """Physical parameters of a cart-pendulum.

    Parameters
    ----------
    M : float
        Cart mass [kg] (paper: 20).
    m : float
        Pendulum mass [kg] (paper: 1.8).
    L : float
        Pendulum length, hinge to bob [m] (paper: 0.3).
    g : float
        Gravity [m/s²] (the paper gives none; 9.81).
    J : float
        Pendulum inertia about its centre of mass [kg m²]; 0 for the point mass.
    l : float or None
        Hinge to centre of mass [m]; ``None`` means ``L`` (point mass).
    """

    M: float = 20.0
    m: float = 1.8
    L: float = 0.3
    g: float = 9.81
    J: float = 0.0
    l: float | None = None

    def __post_init__(self) -> None:
        for name in ("M", "m", "L", "g"):
            _check_positive(name, getattr(self, name))
        if not (_is_number(self.J) and math.isfinite(self.J) and self.J >= 0):
            raise InputError(f"J = {self.J!r} is not allowed: it must be a finite number >= 0")
        if self.l is not None:
            _check_positive("l", self.l)
        # The model divides by det M(q) = (M + m) I - (m l cos θ)² and by m l: values so small or
        # large that these under- or overflow in floating point are refused here, not found later
        # as a division by zero.  Checked at θ = 0, where (m l)² is largest.
        try:
            ml, inertia = self.m * self.lc, self.hinge_inertia  # ** raises OverflowError where * gives inf
            det = (self.M + self.m) * inertia - ml * ml
            products = (ml, inertia, (self.M + self.m) * inertia, ml * ml * self.g, (self.M + self.m) * ml * self.g, det)
        except OverflowError:
            products, det, inertia = (math.inf,), 0.0, 1.0
        # det is a difference: below a few ulps of (M + m) I it is rounding noise (M << m: M + m == m)
        if not all(math.isfinite(v) and v > 2.2e-308 for v in products) or not det > 1e-15 * (self.M + self.m) * inertia:
            raise InputError(f"the plant M = {self.M:g}, m = {self.m:g}, L = {self.L:g}, l = {self.lc:g}, J = {self.J:g}, "
                             f"g = {self.g:g} is outside what floating point can step: its mass matrix or m l g "
                             f"under- or overflows")

    @property
    def lc(self) -> float:
        """Distance from the hinge to the pendulum's centre of mass [m]."""
        return self.L if self.l is None else self.l

    @property
    def hinge_inertia(self) -> float:
        """Pendulum inertia about the hinge, ``J + m l²`` [kg m²]."""
        return self.J + self.m * self.lc**2

    @property
    def equivalent_length(self) -> float:
        """``L_eq = (J + m l²) / (m l)`` [m]: the point-mass pendulum with the same zero dynamics (L for the paper's)."""
        return self.hinge_inertia / (self.m * self.lc)

    def scaled(self, mass_scale: float) -> "CartPoleParams":
        """The same cart-pendulum with ``M`` and ``m`` (and ``J``) multiplied by ``mass_scale``."""
        _check_positive("mass_scale", mass_scale)
        return replace(self, M=self.M * mass_scale, m=self.m * mass_scale, J=self.J * mass_scale)

    def as_dict(self) -> dict[str, float]:
        return {"M": self.M, "m": self.m, "L": self.L, "g": self.g, "J": self.J, "l": self.lc}


class PlantConstants:
    """The products of parameters that :func:`terms` needs, for scalars or per-trial arrays.

    Parameters
    ----------
    M, m, lc, J, g : float or ndarray
        Cart mass, pendulum mass, hinge to centre of mass, inertia about the
        centre of mass, gravity.
    """

    __slots__ = ("M", "m", "lc", "J", "g", "ml", "inertia", "Mm_inertia", "mlmlg", "Mmmlg")

    def __init__(self, M: Any, m: Any, lc: Any, J: Any, g: Any) -> None:
        self.M, self.m, self.lc, self.J, self.g = M, m, lc, J, g
        self.ml = m * lc
        self.inertia = J + self.ml * lc
        self.Mm_inertia = (M + m) * self.inertia  # (p.M + p.m) * inertia
        self.mlmlg = self.ml * self.ml * g  # ml * ml * p.g (then * s * c)
        self.Mmmlg = (M + m) * self.ml * g  # (p.M + p.m) * ml * p.g (then * s)

    @classmethod
    def of(cls, params: "Sequence[CartPoleParams] | CartPoleParams") -> "PlantConstants":
        """Constants of one plant (Python floats) or of one plant per trial (arrays)."""
        if isinstance(params, CartPoleParams):
            return cls(params.M, params.m, params.lc, params.J, params.g)
        import numpy as np

        arr = lambda name: np.array([getattr(p, name) for p in params], dtype=float)  # noqa: E731
        return cls(arr("M"), arr("m"), arr("lc"), arr("J"), arr("g"))

    def row(self) -> tuple[float, float, float, float, float]:
        """``(ml, inertia, (M+m) inertia, ml ml g, (M+m) ml g)``: what the compiled laws take as ``pc``."""
        return (self.ml, self.inertia, self.Mm_inertia, self.mlmlg, self.Mmmlg)


def terms(p: CartPoleParams, theta: float, theta_dot: float) -> tuple[float, float, float, float]:
    """``(f1, f2, b1, b2)`` of eq. 2-3 at the given pendulum state.

    ``y_ddot = f1 + b1 u`` and ``theta_ddot = f2 + b2 u``.  Computed by the compiled
    :func:`nnsmc.kernels.terms`, the one definition every plant step and law uses.
    """
    from . import kernels

    if not isinstance(p, CartPoleParams):
        raise InputError(f"nnsmc.model.terms takes the cart-pendulum's parameters, not {type(p).__name__}: for any "
                         f"system use nnsmc.systems.of(p).terms(p, x)")
    f1, f2, b1, q = kernels.terms(*PlantConstants.of(p).row(), float(theta), float(theta_dot))
    return f1, f2, b1, -q


def mass_matrix(p: CartPoleParams, theta: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Generalised mass matrix of eq. 1 in the coordinates ``(y, theta)``."""
    ml = p.m * p.lc
    off = ml * math.cos(theta)
    return ((p.M + p.m, off), (off, p.hinge_inertia))


def energy(p: CartPoleParams, x: State) -> float:
    """Total mechanical energy (kinetic + potential, zero at the hinge height)."""
    _, yd, th, thd = x
    ml = p.m * p.lc
    kinetic = 0.5 * (p.M + p.m) * yd * yd + ml * yd * thd * math.cos(th) + 0.5 * p.hinge_inertia * thd * thd
    return kinetic + ml * p.g * math.cos(th)


def linearise(p: CartPoleParams) -> tuple[list[list[float]], list[float]]:
    """``(A, B)`` of eq. 2 linearised about the upright equilibrium ``x = 0, u = 0``."""
    ml = p.m * p.lc
    inertia = p.hinge_inertia
    det = (p.M + p.m) * inertia - ml * ml
    a_y = -ml * ml * p.g / det
    a_th = (p.M + p.m) * ml * p.g / det
    A = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, a_y, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, a_th, 0.0]]
    B = [0.0, inertia / det, 0.0, -ml / det]
    return A, B
