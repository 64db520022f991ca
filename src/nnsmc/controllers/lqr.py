"""Infinite-horizon LQR on the nominal model linearised at upright (a baseline beyond the paper).

With the error ``e = (y - yd, y_dot, theta, theta_dot)`` and ``(A, B)`` from
:func:`nnsmc.model.linearise` of the *nominal* plant, the law minimises

    J = ∫ (eᵀ Q e + r u²) dt,   Q = diag(q_y, q_ydot, q_theta, q_thetadot),

which gives ``u = -K e`` with ``K = Bᵀ P / r`` and ``P`` the stabilising
solution of the continuous algebraic Riccati equation
``Aᵀ P + P A - P B Bᵀ P / r + Q = 0`` (:func:`scipy.linalg.solve_continuous_are`);
the optimal cost from ``e0`` is ``e0ᵀ P e0``.

The weights follow Bryson's rule, ``q_i = 1/e_i,ref²`` and
``r = 1/u_ref²``, with the references scaled by the nominal plant so that the
same default design fits the paper's 21.8 kg cart-pendulum and dm_control's
1.1 kg cartpole (docs/baselines.md):

* ``y_ref = 0.05 m``, ``theta_ref = 0.2 rad``: 5 cm of cart error cost as
  much as 0.2 rad of tilt.  A stiff position weight keeps the steady offset
  under the paper's (unmatched) disturbances small: a linear law settles where
  ``k_y e_y + k_theta theta_ss + u_ss = 0``, so the offset is about
  ``(k_theta/k_y) theta_ss``;
* velocities ``v_ref = 1 m/s``, ``omega_ref = sqrt(g/L_eq) · theta_ref``
  (the tilt rate the pendulum's own time scale gives to ``theta_ref``);
* ``u_ref = (M + m) · g · theta_ref``: the force that accelerates the whole
  machine at the acceleration a tilt of ``theta_ref`` produces, so ``r`` scales
  with the square of the mass.

A stiff linear law fed the paper's 2 m set-point step asks for hundreds of
newtons and tilts the pendulum far: without a clip, the 45 of 54 Bryson
weightings tried that kept the pendulum up had (unmatched offset) × (largest
tilt) between 0.023 and 0.040 m rad, and none with an offset under 5 cm tilted
less than 0.60 rad (the criterion allows 0.5).
The position error is therefore clipped to ``±e_max`` (0.2 m) before the gain,
a simple reference governor: far from the target the cart travels at the
speed where ``k_y e_max`` and the velocity feedback balance, and within
``e_max`` the law is the plain LQR (``e_max = none`` removes the clip).

The signal ``lqr_cost`` is the running cost ``½ ∫ (eᵀ Q e + r u²) dt`` (left
Riemann sum with the held force, the unclipped error), comparable with
``½ e0ᵀ P e0``.  An optional force limit ``u_max`` clips the law's output
(``u_raw`` is the unclipped law).
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels
from .. import systems
from ..model import CartPoleParams
from ..params import Param
from .base import Controller
from .limits import U_MAX_PARAM, ForceLimit
from .smc import equivalent_length

# Bryson references (docs/baselines.md): cart error, velocity, tilt.
Y_REF = 0.05  # m
V_REF = 1.0  # m/s
THETA_REF = 0.2  # rad
E_MAX = 0.2  # m, clip of the position error


def omega_ref(p: CartPoleParams) -> float:
    """``sqrt(g / L_eq) · THETA_REF`` [rad/s]: a tilt rate on the pendulum's own time scale."""
    return math.sqrt(p.g / equivalent_length(p)) * THETA_REF


def u_ref(p: CartPoleParams) -> float:
    """``(M + m) g THETA_REF`` [N]: the force that gives the whole machine the acceleration of a THETA_REF tilt."""
    return (p.M + p.m) * p.g * THETA_REF


def lqr_gain(p: CartPoleParams, q: tuple[float, float, float, float], r: float) -> tuple[np.ndarray, np.ndarray]:
    """``(K, P)`` of the LQR for the plant ``p`` linearised at upright.

    Parameters
    ----------
    p : CartPoleParams
        Model to linearise (the controller passes its nominal one).
    q : tuple of 4 floats
        Diagonal of ``Q`` for ``(y - yd, y_dot, theta, theta_dot)``.
    r : float
        Weight of ``u²``.

    Returns
    -------
    K : (4,) ndarray
        Gain row, ``u = -K e``.
    P : (4, 4) ndarray
        Stabilising solution of the CARE.
    """
    from scipy.linalg import solve_continuous_are  # 0.3 s to import: only when an LQR is built

    A, B = systems.of(p).linearise(p)
    A = np.array(A, dtype=float)
    B = np.array(B, dtype=float).reshape(4, 1)
    Q = np.diag(np.asarray(q, dtype=float))
    R = np.array([[float(r)]])
    P = solve_continuous_are(A, B, Q, R)
    K = (B.T @ P / float(r)).ravel()
    return K, P


class LQR(Controller):
    """Linear-quadratic regulator on the nominal linearisation at upright."""

    name = "lqr"
    summary = "infinite-horizon LQR on the nominal model linearised at upright (baseline beyond the paper)"
    signal_names = ("lqr_cost", "u_raw")
    PARAMS = {
        "q_y": Param(round(1.0 / Y_REF**2, 9), "chosen", "weight of (y - yd)² [1/m²]; Bryson's rule with y_ref = 0.05 m", check="nonneg"),
        "q_ydot": Param(1.0 / V_REF**2, "chosen", "weight of y_dot² [s²/m²]; Bryson's rule with v_ref = 1 m/s", check="nonneg"),
        "q_theta": Param(round(1.0 / THETA_REF**2, 9), "chosen", "weight of theta² [1/rad²]; Bryson's rule with theta_ref = 0.2 rad", check="nonneg"),
        "q_thetadot": Param(1.0 / omega_ref(CartPoleParams()) ** 2, "chosen",
                            "weight of theta_dot² [s²/rad²]; Bryson's rule with omega_ref = sqrt(g/L_eq) theta_ref "
                            "(the default design computes it for the nominal plant)", check="nonneg"),
        "r": Param(1.0 / u_ref(CartPoleParams()) ** 2, "chosen",
                   "weight of u² [1/N²]; Bryson's rule with u_ref = (M+m) g theta_ref "
                   "(the default design computes it for the nominal plant)", check="positive"),
        "e_max": Param(E_MAX, "chosen", "clip of the position error y - yd fed to the law [m] (a reference governor "
                       "for large set-point changes); none = the plain LQR", check="positive", optional=True),
        "u_max": U_MAX_PARAM,
    }
    DESIGNS = {
        "default": {
            "q_thetadot": (lambda p: 1.0 / omega_ref(p) ** 2, "chosen"),
            "r": (lambda p: 1.0 / u_ref(p) ** 2, "chosen"),
        },
    }

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        p = self.p
        self.q = (float(p["q_y"]), float(p["q_ydot"]), float(p["q_theta"]), float(p["q_thetadot"]))
        self.r = float(p["r"])
        K, P = lqr_gain(self.nominal, self.q, self.r)
        self.K = K
        self.P = P
        self.gain = np.asarray(K, dtype=float).reshape(4)
        self.e_max = math.inf if p["e_max"] is None else float(p["e_max"])
        self.limit = ForceLimit(p["u_max"])
        self.u_max = self.limit.bound
        self.q_arr = np.array(self.q, dtype=float)
        self.reset()

    def reset(self) -> None:
        self.cost = np.zeros((1, 1))  # the running cost: one trial of the compiled law's state
        self.limit.reset()

    def closed_loop(self) -> np.ndarray:
        """``A - B K`` of the nominal linearisation."""
        A, B = systems.of(self.nominal).linearise(self.nominal)
        return np.array(A) - np.outer(B, self.K)

    LAW_STATE = ("cost",)

    def law_spec(self) -> tuple:
        return (kernels.LAW_LQR, kernels.law_params(kernels.LAW_LQR, yd=self.yd, e_max=self.e_max, u_max=self.u_max,
                                                    r=self.r, dt=self.dt), None, None, self.gain, self.q_arr)
