"""The rotary (Furuta) pendulum: a motor-driven arm with a passive pendulum at its tip (docs/systems/furuta.md).

An arm of length ``L_r`` turns about the world's vertical axis, driven by a motor torque
``tau`` (angle ``phi``, ``phi = 0`` along +x).  At its tip a pendulum of length ``L_p``
swings about the arm's own axis, in the plane perpendicular to the arm (angle ``theta``
from the upright).  Both are uniform thin rods: the arm's inertia about the vertical axis
is ``m_r L_r² / 3``; the pendulum's is ``J_p = m_p L_p² / 12`` about any axis through its
centre perpendicular to it, zero about its own long axis; its centre is ``l_p = L_p / 2``
from its pivot.  The pendulum's hinge axis is the arm's outward axis
``e_r = (cos phi, sin phi, 0)``, so the pendulum points along
``cos(theta) e_z - sin(theta) e_t`` with ``e_t = (-sin phi, cos phi, 0)``: a positive
``theta`` leans it *against* the direction in which the tip moves for a positive ``phi_dot``.

With the constants (:func:`constants`)

    J0 = m_r L_r² / 3 + m_p L_r²   (arm about the axis, plus the pendulum at the tip),
    J2 = J_p + m_p l_p²            (pendulum about its pivot),
    K  = m_p L_r l_p,   G = m_p g l_p,

the Lagrangian is ``T - V`` with

    T = ½ (J0 + J2 sin²theta) phi'² - K cos(theta) phi' theta' + ½ J2 theta'²,   V = G cos(theta),

and Euler-Lagrange gives ``M(q) [phi'', theta''] + h = [tau, 0]``:

    M  = [[J0 + J2 sin²theta, -K cos theta], [-K cos theta, J2]],
    h1 = 2 J2 sin cos phi' theta' + K sin theta'²,   h2 = -J2 sin cos phi'² - G sin.

Default parameters: the Quanser QUBE-Servo 2 with its rotary pendulum module (QUBE-Servo 2
User Manual, system parameters table; the same numbers in Quanser's courseware file
``qube2_rotpen_param.m``).  The courseware's viscous damping (arm ``D_r = 0.0015``, pendulum
``D_p = 0.0005`` N m s/rad), the motor's rotor and the hub's inertia are left out: the model
and its twin are undamped, as the family's interface asks.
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

NAME = "furuta"
SUMMARY = ("rotary (Furuta) pendulum: an arm turned by a motor about the vertical, a passive pendulum at its tip "
           "balanced upright")
COORDINATES = (("phi", "rad"), ("phi_dot", "rad/s"), ("theta", "rad"), ("theta_dot", "rad/s"))
INPUT = ("tau", "N m")

_SHEET = "Quanser QUBE-Servo 2 User Manual, system parameters table (also in the courseware's qube2_rotpen_param.m)"
PARAMS: dict[str, Param] = {
    "m_r": Param(0.095, "chosen", f"rotary arm mass m_r [kg] ({_SHEET}), a uniform thin rod", check="positive"),
    "L_r": Param(0.085, "chosen", f"rotary arm length L_r, pivot to the pendulum's hinge [m] ({_SHEET})",
                 check="positive"),
    "m_p": Param(0.024, "chosen", f"pendulum link mass m_p [kg] ({_SHEET}), a uniform thin rod", check="positive"),
    "L_p": Param(0.129, "chosen", f"pendulum link length L_p [m] ({_SHEET}); its centre is at L_p / 2 from the "
                 "hinge", check="positive"),
    "g": Param(9.81, "chosen", "gravity [m/s^2] (the courseware's value)", check="positive"),
}
MASS_NAMES: tuple[str, ...] = ("m_r", "m_p")  # the rods' inertias follow from their masses

# The data sheet's motor and amplifier: k_m = k_t = 0.042 N m/A (V s/rad), R_m = 8.4 Ohm, and the
# amplifier's recommended output range of +-10 V.  At stall (no back-EMF) the current is V / R_m,
# so the largest torque is k_t V / R_m = 0.042 * 10 / 8.4 = 0.05 N m.
K_M, R_M, V_MAX = 0.042, 8.4, 10.0
U_MAX = K_M * V_MAX / R_M
QPOS = (0, 1)  # the arm's hinge "arm", then the pendulum's hinge "pendulum", in models/furuta.xml
MODEL_FILE = "furuta.xml"

# MuJoCo rejects a body with a principal inertia below mjMINVAL = 1e-15: a thin rod's about its own
# long axis is written as this one.  The pendulum's enters M11 as 2e-15 cos²theta, a relative 5e-12
# of the default J0, and is the twin's only difference from the model (1e-14 gave 1.1e-9 relative
# in the accelerations, 2e-15 gives 2e-10); the arm's long axis never turns.
ROD_AXIS_INERTIA = 2e-15



@dataclass(frozen=True)
class Params(DeclaredParams, declared=PARAMS, scaled=MASS_NAMES):
    """Physical parameters of the rotary pendulum (defaults: :data:`PARAMS`, the QUBE-Servo 2)."""

    def check_steppable(self) -> None:
        # terms_closed multiplies the constants pairwise and divides by det M = (J0 + J2 sin²) J2 - K² cos²,
        # smallest at theta = 0 (J0 J2 - K² = m_r L_r² J2 / 3 + m_p L_r² J_p > 0): refuse values whose
        # constants or their products under- or overflow, or whose determinant is rounding noise.
        try:
            k = constants(self)
            products = (k[0] * k[1], k[2] * k[2], (k[0] + k[1]) * k[1])
            det = products[0] - products[1]
        except OverflowError:
            k, products, det = (math.inf,) * 5, (math.inf,), 0.0
        if not (all(math.isfinite(v) and v >= TINY for v in k[:4] + products) and det > 1e-12 * products[0]):
            raise InputError(f"the Furuta pendulum {self.shown()} is outside what floating point can step: its "
                             f"mass matrix or m_p g l_p under- or overflows")

    @property
    def l_p(self) -> float:
        """Hinge to the pendulum's centre of mass, ``L_p / 2`` [m]."""
        return 0.5 * self.L_p

    @property
    def J_r(self) -> float:
        """Arm's inertia about its centre, ``m_r L_r² / 12`` [kg m²] (uniform thin rod)."""
        return self.m_r * self.L_r * self.L_r / 12.0

    @property
    def J_p(self) -> float:
        """Pendulum's inertia about its centre, ``m_p L_p² / 12`` [kg m²] (uniform thin rod)."""
        return self.m_p * self.L_p * self.L_p / 12.0





def constants(p: Params) -> tuple[float, float, float, float, float]:
    """``(J0, J2, K, G, 0.0)``.

    ``J0 = m_r L_r² / 3 + m_p L_r²`` (arm about the vertical axis with the pendulum's mass at
    its tip), ``J2 = J_p + m_p l_p²`` (pendulum about its hinge), ``K = m_p L_r l_p``,
    ``G = m_p g l_p``; the fifth is unused (0.0).
    """
    l_p = p.l_p
    j0 = (p.J_r + p.m_r * (0.5 * p.L_r) ** 2) + p.m_p * p.L_r * p.L_r
    j2 = p.J_p + p.m_p * l_p * l_p
    return (j0, j2, p.m_p * p.L_r * l_p, p.m_p * p.g * l_p, 0.0)


def terms_closed(k0: float, k1: float, k2: float, k3: float, k4: float,
                 x1: float, x2: float, x3: float, x4: float) -> tuple[float, float, float, float]:
    """``(f1, f2, b1, b2)``: ``phi_ddot = f1 + b1 tau``, ``theta_ddot = f2 + b2 tau``.

    The compiled core's own closed form (:func:`nnsmc.kernels.system_terms`, kind
    ``kernels.DYN_FURUTA``, derived in docs/systems/), so that the tests' symbolic check of
    this function checks the arithmetic every plant step and law uses: one definition.
    """
    f1, f2, b1, q = kernels.system_terms(kernels.DYN_FURUTA, k0, k1, k2, k3, k4, x1, x2, x3, x4,
                                         math.sin(x3), math.cos(x3))
    return f1, f2, b1, -q

def mass_matrix(p: Params, x: Sequence[float]) -> np.ndarray:
    """``M(q)`` in the order ``(phi, theta)``."""
    j0, j2, k, _, _ = constants(p)
    s, c = math.sin(float(x[2])), math.cos(float(x[2]))
    return np.array([[j0 + j2 * s * s, -k * c], [-k * c, j2]])


def bias(p: Params, x: Sequence[float]) -> np.ndarray:
    """``h(q, q')`` with ``M [phi'', theta''] + h = [tau, 0]``: Coriolis, centrifugal and gravity terms."""
    _, j2, k, gm, _ = constants(p)
    _, v, th, w = (float(q) for q in x)
    s, c = math.sin(th), math.cos(th)
    return np.array([2.0 * j2 * s * c * v * w + k * s * w * w, -j2 * s * c * v * v - gm * s])


def energy(p: Params, x: Sequence[float]) -> float:
    """Kinetic plus potential energy [J], the potential zero at the arm's height (``G`` upright at rest)."""
    j0, j2, k, gm, _ = constants(p)
    _, v, th, w = (float(q) for q in x)
    s, c = math.sin(th), math.cos(th)
    kinetic = 0.5 * (j0 + j2 * s * s) * v * v - k * c * v * w + 0.5 * j2 * w * w
    return kinetic + gm * c


def apply_params(spec: Any, p: Params) -> None:
    """Write ``p`` into the parsed twin ``models/furuta.xml``; the caller compiles.

    Edits bodies ``arm`` (mass, centre at ``L_r / 2``, rod inertia) and ``pendulum`` (its
    hinge at the arm's tip, mass, centre at ``L_p / 2``, rod inertia; :data:`ROD_AXIS_INERTIA`
    about each rod's own axis), the geoms ``arm``, ``pendulum``, ``tip`` and gravity.
    """
    arm, pend, arm_rod, pend_rod, tip = twin_parts(spec, "the Furuta twin", ("arm", "pendulum"),
                                                   ("arm", "pendulum", "tip"))
    L_r, L_p = float(p.L_r), float(p.L_p)
    arm.mass = float(p.m_r)
    arm.ipos = [0.5 * L_r, 0.0, 0.0]
    arm.inertia = [ROD_AXIS_INERTIA, float(p.J_r), float(p.J_r)]  # the rod lies along the arm's x
    pend.pos = [L_r, 0.0, 0.0]
    pend.mass = float(p.m_p)
    pend.ipos = [0.0, 0.0, float(p.l_p)]
    pend.inertia = [float(p.J_p), float(p.J_p), ROD_AXIS_INERTIA]  # the rod lies along the pendulum's z
    arm_rod.fromto = [0.0, 0.0, 0.0, L_r, 0.0, 0.0]
    pend_rod.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, L_p]
    tip.pos = [0.0, 0.0, L_p]
    spec.option.gravity = [0.0, 0.0, -float(p.g)]


# --- an energy-based swing-up (optional; not one of the family's laws) ------------------------
SWINGUP_GAIN = 3000.0  # chosen [rad/s^2 per J]: tried 2000-20000 on the QUBE (docs/systems/furuta.md)
SWINGUP_ARM_KP, SWINGUP_ARM_KD = 80.0, 8.0  # chosen [1/s^2], [1/s]: the arm's PD pull towards phi = 0


def pendulum_energy(p: Params, x: Sequence[float]) -> float:
    """The pendulum's own energy ``½ J2 theta'² + G cos theta`` [J] (the arm at rest); ``G`` upright at rest."""
    _, j2, _, gm, _ = constants(p)
    return 0.5 * j2 * float(x[3]) ** 2 + gm * math.cos(float(x[2]))


def swingup_torque(p: Params, x: Sequence[float], gain: float = SWINGUP_GAIN, u_max: float = U_MAX, *,
                   arm_kp: float = SWINGUP_ARM_KP, arm_kd: float = SWINGUP_ARM_KD) -> float:
    """Torque [N m] that pumps the pendulum's energy towards its upright value (Åström and Furuta's idea).

    The pendulum's energy ``E`` (:func:`pendulum_energy`) changes as ``dE/dt = theta' (K cos theta phi''
    + J2 sin cos phi'²)``: an arm acceleration of the sign of ``theta' cos theta`` raises it.  The law
    asks the arm for

        a = gain (G - E) sgn(theta' cos theta) - arm_kp phi - arm_kd phi'

    (``sgn(0) = +1``, so that it starts from rest hanging down; the PD terms keep the arm near
    ``phi = 0``) and returns the torque that gives it on the model, ``(a - f1) / b1``, clipped to
    ``±u_max``.  It does not catch the pendulum: a balancing law takes over near the upright.
    """
    k = constants(p)
    xs = tuple(float(v) for v in x)
    e = pendulum_energy(p, xs)
    pump = 1.0 if xs[3] * math.cos(xs[2]) >= 0.0 else -1.0
    a = gain * (k[3] - e) * pump - arm_kp * xs[0] - arm_kd * xs[1]
    f1, _, b1, _ = terms_closed(*k, *xs)
    return min(max((a - f1) / b1, -u_max), u_max)


# --- what the controller ``swingup`` reads (nnsmc.controllers.swingup; docs/systems/swingup.md) ------
SWINGUP_GAINS: dict[str, Param] = {
    "gain": Param(SWINGUP_GAIN, "chosen", "energy gain of swingup_torque [rad/s^2 per J]: tried 2000-20000 on the "
                  "QUBE (docs/systems/furuta.md, energy swing-up)", check="positive"),
    "arm_kp": Param(SWINGUP_ARM_KP, "chosen", "the arm's PD pull towards phi = 0 during the swing-up, stiffness "
                    "[1/s^2]; the same sweep", check="nonneg"),
    "arm_kd": Param(SWINGUP_ARM_KD, "chosen", "the same PD's damping [1/s]; the same sweep", check="nonneg"),
}
SWINGUP_START = (0.0, 0.0, math.pi, 0.0)  # hanging at rest: sgn(0) = +1 in the law starts the swing
SWINGUP_DURATION = 10.0  # [s] chosen: the law reaches |theta| < 0.3 rad in 3.3 s, the catch settles in ~2 s more
SWINGUP_WRAPS = (False, True)  # theta wraps; the arm angle phi does not (its target yd is an absolute angle)
swingup_energy = pendulum_energy  # the energy the law drives to G (its value upright at rest)
