"""The overhead crane: a trolley on a rail carrying a load on a cable (docs/systems/crane.md).

A trolley (mass ``M``) runs on a horizontal rail, driven by a motor force ``F``; a load
(point mass ``m``) hangs from it on a rigid, massless cable of length ``l``.  ``y`` is the
trolley's position, ``theta`` the cable's angle from hanging down, positive with the
cart-pole's hinge convention: the load is at ``(y + l sin theta, -l cos theta)``.  The task
is to bring the load to a target with little sway; the equilibrium hangs down (``x = 0``).

With ``I = m l²`` the Lagrangian is ``T - V``,

    T = ½ (M + m) y'² + m l cos(theta) y' theta' + ½ I theta'²,   V = -m g l cos(theta),

which is the cart-pole's (:mod:`nnsmc.model`, bob at ``(y + l sin theta, l cos theta)``)
with ``g`` replaced by ``-g``: the kinetic energies agree term by term and only the sign
of the potential differs.  So :func:`constants` are the cart-pole's products
(:meth:`nnsmc.model.PlantConstants.row`) with ``g`` negated and :func:`terms_closed` is the
cart-pole's formula (:func:`nnsmc.kernels.terms_sc`) in the same arithmetic order; the
compiled cart-pole terms serve the crane unchanged, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .. import kernels
from ..errors import InputError
from .base import TINY, DeclaredParams, twin_parts
from ..params import Param

NAME = "crane"
SUMMARY = ("overhead crane: a trolley on a rail driven by a force, a load hanging on a cable, brought to a "
           "target with little sway")
COORDINATES = (("y", "m"), ("y_dot", "m/s"), ("theta", "rad"), ("theta_dot", "rad/s"))
INPUT = ("F", "N")

_LAB = "a laboratory-scale crane (chosen, no data sheet)"
PARAMS: dict[str, Param] = {
    "M": Param(1.0, "chosen", f"trolley mass M [kg]: {_LAB}; tabletop crane trolleys weigh about 1 kg",
               check="positive"),
    "m": Param(0.5, "chosen", f"load mass m [kg], a point mass: {_LAB}; half the trolley's, so the load's "
               "sway moves the trolley visibly", check="positive"),
    "l": Param(0.5, "chosen", f"cable length l, trolley pivot to load [m]: {_LAB}; sway period "
               "2 pi sqrt(l/g) = 1.42 s", check="positive"),
    "g": Param(9.81, "chosen", "gravity [m/s^2], the usual standard value", check="positive"),
}
MASS_NAMES: tuple[str, ...] = ("M", "m")
# Chosen, not from a data sheet: 10 N accelerates trolley and load (1.5 kg) at up to 6.7 m/s²,
# enough for a 1 m move within about one sway period, as the motors of tabletop cranes allow.
U_MAX = 10.0
QPOS = (0, 1)  # the slide joint "slider", then the hinge "hinge", in models/crane.xml
MODEL_FILE = "crane.xml"

# MuJoCo rejects a body with exactly zero inertia: the point load gets this one in the twin
# (as the cart-pole's bob; relative error 8e-12 in the default m l²).
POINT_INERTIA = 1e-12



@dataclass(frozen=True)
class Params(DeclaredParams, declared=PARAMS, scaled=MASS_NAMES):
    """Physical parameters of the overhead crane (defaults: :data:`PARAMS`)."""

    def check_steppable(self) -> None:
        # terms_closed divides by det M(q) = (M + m) I - (m l cos theta)², smallest at theta = 0,
        # where it is M m l²: refuse values whose constants under- or overflow, or whose
        # determinant is rounding noise (M << m: M + m == m), instead of stepping NaN later.
        try:
            k = constants(self)
            det = k[2] - k[0] * k[0]
        except OverflowError:
            k, det = (math.inf,) * 5, 0.0
        if not (all(math.isfinite(v) and abs(v) >= TINY for v in k) and det > 1e-15 * k[2]):
            raise InputError(f"the crane {self.shown()} is outside what floating point can step: its mass "
                             f"matrix or m l g under- or overflows")





def constants(p: Params) -> tuple[float, float, float, float, float]:
    """``(m l, I, (M+m) I, -(m l)² g, -(M+m) m l g)`` with ``I = m l²``.

    The cart-pole's products (:meth:`nnsmc.model.PlantConstants.row` with ``J = 0``), computed
    in the same order, with ``g`` negated: gravity restores the hanging load.
    """
    ml = p.m * p.l
    inertia = 0.0 + ml * p.l  # J + m l l of the cart-pole with J = 0 (the same bits)
    g = -p.g
    return (ml, inertia, (p.M + p.m) * inertia, ml * ml * g, (p.M + p.m) * ml * g)


def terms_closed(k0: float, k1: float, k2: float, k3: float, k4: float,
                 x1: float, x2: float, x3: float, x4: float) -> tuple[float, float, float, float]:
    """``(f1, f2, b1, b2)``: ``y_ddot = f1 + b1 F``, ``theta_ddot = f2 + b2 F``.

    The compiled core's own closed form (:func:`nnsmc.kernels.system_terms`, kind
    ``kernels.DYN_CARTPOLE``, derived in docs/systems/), so that the tests' symbolic check of
    this function checks the arithmetic every plant step and law uses: one definition.
    """
    f1, f2, b1, q = kernels.system_terms(kernels.DYN_CARTPOLE, k0, k1, k2, k3, k4, x1, x2, x3, x4,
                                         math.sin(x3), math.cos(x3))
    return f1, f2, b1, -q

def mass_matrix(p: Params, x: Sequence[float]) -> np.ndarray:
    """``M(q)`` in the order ``(y, theta)``."""
    ml = p.m * p.l
    off = ml * math.cos(float(x[2]))
    return np.array([[p.M + p.m, off], [off, ml * p.l]])


def bias(p: Params, x: Sequence[float]) -> np.ndarray:
    """``h(q, q')`` with ``M [y'', theta''] + h = [F, 0]``: centrifugal and gravity terms."""
    ml = p.m * p.l
    th, w = float(x[2]), float(x[3])
    return np.array([-ml * w * w * math.sin(th), ml * p.g * math.sin(th)])


def energy(p: Params, x: Sequence[float]) -> float:
    """Kinetic plus potential energy [J], the potential zero at the trolley's pivot."""
    _, v, th, w = (float(q) for q in x)
    ml = p.m * p.l
    kinetic = 0.5 * (p.M + p.m) * v * v + ml * math.cos(th) * v * w + 0.5 * ml * p.l * w * w
    return kinetic - ml * p.g * math.cos(th)


def push_constants(p: Params) -> tuple[float, float]:
    """``(M + m, l)``, as the cart-pole's: a horizontal push ``F`` on the load, at ``y + l sin theta``
    like the cart-pole's bob, has the generalised forces ``(F, F l cos theta)``."""
    return p.M + p.m, p.l


def apply_params(spec: Any, p: Params) -> None:
    """Write ``p`` into the parsed twin ``models/crane.xml``; the caller compiles.

    Edits bodies ``trolley`` (mass) and ``load`` (mass, centre of mass at the cable's end,
    :data:`POINT_INERTIA`), the geoms ``cable`` and ``load`` and gravity.
    """
    trolley, load, cable, bob = twin_parts(spec, "the crane twin", ("trolley", "load"), ("cable", "load"))
    trolley.mass = float(p.M)
    load.mass = float(p.m)
    load.ipos = [0.0, 0.0, -float(p.l)]
    load.inertia = [POINT_INERTIA, POINT_INERTIA, POINT_INERTIA]
    cable.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, -float(p.l)]
    bob.pos = [0.0, 0.0, -float(p.l)]
    spec.option.gravity = [0.0, 0.0, -float(p.g)]
