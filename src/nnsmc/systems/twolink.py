"""The two-link mechanism shared by the pendubot and the acrobot (docs/systems/twolink.md).

Two rigid links in a vertical plane.  Joint 1 (the shoulder) is fixed to the base, joint 2
(the elbow) sits at the end of link 1.  ``q1`` is link 1's angle from the upright, ``q2`` the
elbow angle of link 2 *relative to* link 1; both follow the cart-pole's hinge convention, so
the elbow is at ``(L1 sin q1, L1 cos q1)`` and link 2's centre of mass at
``(L1 sin q1 + l2 sin(q1 + q2), L1 cos q1 + l2 cos(q1 + q2))``.

With the five constants of Spong's (and Block's) standard form, gravity folded in,

    theta1 = m1 l1² + m2 L1² + J1,   theta2 = m2 l2² + J2,   theta3 = m2 L1 l2,
    theta4 = (m1 l1 + m2 L1) g,      theta5 = m2 l2 g,

the Lagrangian is ``T - V`` with

    T = ½ theta1 q1'² + ½ theta2 (q1' + q2')² + theta3 cos q2 q1' (q1' + q2'),
    V = theta4 cos q1 + theta5 cos(q1 + q2),

and Euler-Lagrange gives ``M(q) q'' + h(q, q') = tau`` in joint order ``(q1, q2)``:

    M = [[theta1 + theta2 + 2 theta3 cos q2, theta2 + theta3 cos q2],
         [theta2 + theta3 cos q2,            theta2                ]]
    h1 = -theta3 sin q2 (2 q1' q2' + q2'²) - theta4 sin q1 - theta5 sin(q1 + q2)
    h2 =  theta3 sin q2 q1'² - theta5 sin(q1 + q2)

``det M = theta1 theta2 - theta3² cos² q2 > 0``.  The pendubot drives joint 1, the acrobot
joint 2; :mod:`nnsmc.systems.pendubot` and :mod:`nnsmc.systems.acrobot` order the state as
(actuated, rate, passive, rate) and hold the closed-form ``f1, f2, b1, b2``.

Default parameters: the RealAIGym double pendulum (DFKI underactuated lab, project
``double_pendulum``), design C.1, identified parameter set ``model_1.0``, the set its
simulation leaderboards use for both the pendubot and the acrobot.  That project gives each
link's inertia ``I`` about its *joint*; here ``J = I - m r²`` is the inertia about the centre
of mass.  Its leaderboards set motor inertia, damping and Coulomb friction to zero, as the
twin does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import InputError
from .base import TINY, DeclaredParams, is_number, twin_parts
from ..params import Param

# --- the RealAIGym double pendulum, design C.1, model_1.0 (data/system_identification/
# identified_parameters/design_C.1/model_1.0/model_parameters.yml of the double_pendulum project)
_SOURCE = "RealAIGym double pendulum, design C.1, identified parameters model_1.0"
_M1, _M2 = 0.5234602302310271, 0.6255677234174437  # m1, m2 [kg]
_L1, _L2 = 0.2, 0.3  # l1, l2 there: joint to joint, joint to tip [m]
_R1, _R2 = 0.2, 0.25569305436052964  # r1, r2 there: joint to centre of mass [m]
_I1, _I2 = 0.031887199591513114, 0.05086984812807257  # I1, I2 there: inertia about the joint [kg m^2]

PARAMS: dict[str, Param] = {
    "m1": Param(_M1, "chosen", f"mass of link 1 [kg] ({_SOURCE})", check="positive"),
    "m2": Param(_M2, "chosen", f"mass of link 2 [kg] ({_SOURCE})", check="positive"),
    "L1": Param(_L1, "chosen", f"length of link 1, shoulder to elbow [m] ({_SOURCE})", check="positive"),
    "L2": Param(_L2, "chosen", f"length of link 2, elbow to tip [m]; drawn only, it does not enter the dynamics "
                f"({_SOURCE})", check="positive"),
    "l1": Param(_R1, "chosen", f"shoulder to the centre of mass of link 1 [m] ({_SOURCE}: r1)", check="nonneg"),
    "l2": Param(_R2, "chosen", f"elbow to the centre of mass of link 2 [m] ({_SOURCE}: r2)", check="nonneg"),
    "J1": Param(_I1 - _M1 * _R1**2, "chosen", f"inertia of link 1 about its centre of mass [kg m^2]: I1 - m1 r1^2 "
                f"of the {_SOURCE} (I1 there is about the shoulder)", check="nonneg"),
    "J2": Param(_I2 - _M2 * _R2**2, "chosen", f"inertia of link 2 about its centre of mass [kg m^2]: I2 - m2 r2^2 "
                f"of the {_SOURCE} (I2 there is about the elbow)", check="nonneg"),
    "g": Param(9.81, "chosen", f"gravity [m/s^2] (the value of the {_SOURCE})", check="positive"),
}
MASS_NAMES: tuple[str, ...] = ("m1", "m2", "J1", "J2")

# MuJoCo rejects a body with exactly zero inertia: a link with J = 0 gets this one in the twin
# (as the cart-pole's point mass, nnsmc.plants.mujoco_model.POINT_INERTIA).
POINT_INERTIA = 1e-12
# det M / (theta1 theta2) below this is rounding noise in theta1 theta2 - theta3² cos² q2:
# the accelerations would lose more than four digits.
_DET_FLOOR = 1e-12



@dataclass(frozen=True)
class TwoLinkParams(DeclaredParams, declared=PARAMS, scaled=MASS_NAMES):
    """Physical parameters of the two-link mechanism (defaults: :data:`PARAMS`)."""

    def check_steppable(self) -> None:
        # The closed form divides by det M and multiplies the constants pairwise: refuse values
        # whose constants under- or overflow instead of stepping NaN later.
        try:
            k = constants(self)
            pairs = max(abs(v) for v in k) ** 2
            ratio = (k[0] * k[1] - k[2] * k[2]) / (k[0] * k[1])
        except (OverflowError, ZeroDivisionError):
            k, pairs, ratio = (math.inf,) * 5, math.inf, 0.0
        coupled = self.l2 > 0  # theta3 and theta5 are exactly 0 when l2 = 0
        must_be_normal = (k[0], k[1], k[3], k[0] * k[1]) + ((k[2], k[4]) if coupled else ())
        if not (all(math.isfinite(v) for v in k) and math.isfinite(pairs) and all(v >= TINY for v in must_be_normal)):
            raise InputError(f"the two-link plant {self.shown()} is outside what floating point can step: "
                             f"its constants theta1..theta5 under- or overflow")
        if not ratio > _DET_FLOOR:
            raise InputError(f"the two-link plant {self.shown()} is not allowed: its mass matrix is singular "
                             f"(det M / (theta1 theta2) = {ratio:.3g} must be > {_DET_FLOOR:g}; give link 2 "
                             f"an inertia J2 > 0 or link 1 a moment m1 l1^2 + J1 > 0)")





def constants(p: TwoLinkParams) -> tuple[float, float, float, float, float]:
    """``(theta1, ..., theta5)`` of the standard form, gravity folded into theta4 and theta5."""
    return (p.m1 * p.l1 * p.l1 + p.m2 * p.L1 * p.L1 + p.J1,
            p.m2 * p.l2 * p.l2 + p.J2,
            p.m2 * p.L1 * p.l2,
            (p.m1 * p.l1 + p.m2 * p.L1) * p.g,
            p.m2 * p.l2 * p.g)


def joint_mass_matrix(p: TwoLinkParams, q2: float) -> np.ndarray:
    """``M(q)`` in joint order ``(q1, q2)``; it depends on the elbow angle only."""
    t1, t2, t3, _, _ = constants(p)
    c2 = math.cos(q2)
    off = t2 + t3 * c2
    return np.array([[t1 + t2 + 2.0 * t3 * c2, off], [off, t2]])


def joint_bias(p: TwoLinkParams, q1: float, q2: float, q1_dot: float, q2_dot: float) -> np.ndarray:
    """``h(q, q')`` (Coriolis, centrifugal and gravity) in joint order ``(q1, q2)``."""
    _, _, t3, t4, t5 = constants(p)
    s2, g12 = math.sin(q2), t5 * math.sin(q1 + q2)
    return np.array([-t3 * s2 * (2.0 * q1_dot * q2_dot + q2_dot * q2_dot) - t4 * math.sin(q1) - g12,
                     t3 * s2 * q1_dot * q1_dot - g12])


def joint_energy(p: TwoLinkParams, q1: float, q2: float, q1_dot: float, q2_dot: float) -> float:
    """Kinetic plus potential energy [J], the potential zero at the shoulder's height."""
    t1, t2, t3, t4, t5 = constants(p)
    w2 = q1_dot + q2_dot  # absolute angular velocity of link 2
    kinetic = 0.5 * t1 * q1_dot * q1_dot + 0.5 * t2 * w2 * w2 + t3 * math.cos(q2) * q1_dot * w2
    return kinetic + t4 * math.cos(q1) + t5 * math.cos(q1 + q2)


def linearise(p: TwoLinkParams, order: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` at the upright ``x = 0, u = 0`` in closed form, the state ordered by ``order``.

    ``order`` = (actuated, passive) joint indices in joint order (0 shoulder, 1 elbow): (0, 1)
    for the pendubot, (1, 0) for the acrobot.  Upright, ``M0 q'' - G q = e_actuated u`` with
    ``M0 = M(0)`` and ``G = [[theta4 + theta5, theta5], [theta5, theta5]]`` (h linearised).
    """
    t1, t2, t3, t4, t5 = constants(p)
    ix = np.ix_(order, order)
    m0 = np.array([[t1 + t2 + 2.0 * t3, t2 + t3], [t2 + t3, t2]])[ix]
    g0 = np.array([[t4 + t5, t5], [t5, t5]])[ix]
    inv = np.linalg.inv(m0)
    k = inv @ g0
    A = np.array([[0.0, 1.0, 0.0, 0.0], [k[0, 0], 0.0, k[0, 1], 0.0],
                  [0.0, 0.0, 0.0, 1.0], [k[1, 0], 0.0, k[1, 1], 0.0]])
    return A, np.array([0.0, inv[0, 0], 0.0, inv[1, 0]])


@dataclass(frozen=True)
class Drive:
    """Which joint the motor drives: the pendubot's shoulder or the acrobot's elbow.

    ``kind`` is the closed form of :func:`nnsmc.kernels.system_terms` (``DYN_PENDUBOT`` or
    ``DYN_ACROBOT``); ``order`` the (actuated, passive) joint indices in joint order (0 shoulder,
    1 elbow), so that the state is ``x = (q_a, q_a', q_p, q_p')``.  The methods are the system
    module's interface (:mod:`nnsmc.systems`), written once for both.
    """

    kind: int
    order: tuple[int, int]

    def interface(self) -> tuple[Any, Any, Any, Any, Any]:
        """The module functions ``(terms_closed, mass_matrix, bias, energy, linearise)``."""
        return self.terms_closed, self.mass_matrix, self.bias, self.energy, self.linearise

    def joints(self, x: Sequence[float]) -> tuple[float, float, float, float]:
        """``(q1, q2, q1', q2')`` in joint order from the state ``x``."""
        a, a_dot, p, p_dot = state_vector(x)
        return (a, p, a_dot, p_dot) if self.order == (0, 1) else (p, a, p_dot, a_dot)

    @property
    def terms_closed(self) -> Any:
        """The module's ``terms_closed``: a plain function (numba compiles it) of the drive's kind."""
        from .. import kernels

        kind = self.kind

        def terms_closed(k0: float, k1: float, k2: float, k3: float, k4: float,
                         x1: float, x2: float, x3: float, x4: float) -> tuple[float, float, float, float]:
            """``(f1, f2, b1, b2)`` with ``x2' = f1 + b1 u`` (actuated) and ``x4' = f2 + b2 u`` (passive).

            The compiled core's own closed form (derived in docs/systems/twolink.md), so that the
            tests' symbolic check of this function checks the arithmetic every plant step and law
            uses: one definition.
            """
            f1, f2, b1, q = kernels.system_terms(kind, k0, k1, k2, k3, k4, x1, x2, x3, x4,
                                                 math.sin(x3), math.cos(x3))
            return f1, f2, b1, -q

        return terms_closed

    def mass_matrix(self, p: TwoLinkParams, x: Sequence[float]) -> np.ndarray:
        """``M`` in the state's order (actuated, passive)."""
        m = joint_mass_matrix(p, self.joints(x)[1])
        return m if self.order == (0, 1) else m[::-1, ::-1].copy()

    def bias(self, p: TwoLinkParams, x: Sequence[float]) -> np.ndarray:
        """``h`` with ``M [x2', x4'] + h = [u, 0]``, in the state's order."""
        h = joint_bias(p, *self.joints(x))
        return h if self.order == (0, 1) else h[::-1].copy()

    def energy(self, p: TwoLinkParams, x: Sequence[float]) -> float:
        """Kinetic plus potential energy [J] (potential zero at the shoulder's height)."""
        return joint_energy(p, *self.joints(x))

    def linearise(self, p: TwoLinkParams) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` at the upright ``x = 0, u = 0`` in closed form (:func:`linearise`)."""
        return linearise(p, self.order)


def state_vector(x: Sequence[float]) -> tuple[float, float, float, float]:
    """``x`` as four finite floats, or :class:`InputError`."""
    try:
        values = tuple(float(v) for v in x)
    except (TypeError, ValueError):
        raise InputError(f"x = {x!r} is not allowed: it must be 4 numbers") from None
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise InputError(f"x = {x!r} is not allowed: it must be 4 finite numbers")
    return values  # type: ignore[return-value]


def wrap(angle: float) -> float:
    """``angle`` brought into [-pi, pi] (the swing-up laws' distance from the upright)."""
    return math.remainder(angle, 2.0 * math.pi)


def check_positive(**values: float) -> None:
    """:class:`InputError` unless every value is a finite number > 0 (gains, torque limits)."""
    for name, value in values.items():
        if not (is_number(value) and math.isfinite(value) and value > 0):
            raise InputError(f"{name} = {value!r} is not allowed: it must be a finite number > 0")


def apply_params(spec: "mujoco.MjSpec", p: TwoLinkParams) -> None:  # noqa: F821 (mujoco imported lazily)
    """Write ``p`` into a parsed two-link twin (``models/pendubot.xml`` or ``models/acrobot.xml``).

    Edits bodies ``link1``, ``link2`` (mass, centre of mass, inertia, the elbow's position),
    the capsules ``link1``, ``link2``, the spheres ``elbow``, ``tip`` and gravity; the caller
    compiles.  A zero ``J`` is written as :data:`POINT_INERTIA` (MuJoCo rejects zero).
    """
    link1, link2, rod1, rod2, elbow, tip = twin_parts(spec, "a two-link twin", ("link1", "link2"),
                                                      ("link1", "link2", "elbow", "tip"))
    for body, m, l, J in ((link1, p.m1, p.l1, p.J1), (link2, p.m2, p.l2, p.J2)):
        body.mass = float(m)
        body.ipos = [0.0, 0.0, float(l)]
        inertia = float(J) if J > 0 else POINT_INERTIA
        body.inertia = [inertia, inertia, inertia]  # only the y entry (the hinge axis) matters in the plane
    link2.pos = [0.0, 0.0, float(p.L1)]
    rod1.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, float(p.L1)]
    rod2.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, float(p.L2)]
    elbow.pos = [0.0, 0.0, float(p.L1)]
    tip.pos = [0.0, 0.0, float(p.L2)]
    spec.option.gravity = [0.0, 0.0, -float(p.g)]
