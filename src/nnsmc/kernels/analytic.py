"""The analytic plant's step: classical RK4 of eq. 14 for any number of trials, in place.

A trial's constants are one row of a parameter matrix whose columns are named here (``ML`` ...
:data:`N_PLANT_COLS`); ``nnsmc run``'s analytic plant is the one-trial case
(:mod:`nnsmc.plants.analytic`), a sweep's the many-trial one.
"""

from __future__ import annotations

import math

from numba import njit

from .disturbance import state_accel, time_accel
from .dynamics import DYN_CARTPOLE, family_terms, terms_sc
from .numeric import JIT


# columns of the analytic plant's per-trial parameter matrix (BatchAnalyticPlant.P): the system's
# 5 constants (named after the cart-pole's products), the scenario, the push (cart-pole kinds) and the kind
(ML, INERTIA, MM_INERTIA, MLMLG, MMMLG, D1, D2_AMP, D2_OMEGA, D2_PHASE, FU1, FU2,
 MT, PUSH_F, PUSH_T0, PUSH_T1, PUSH_BOB, LEVER, KIND) = range(18)
N_PLANT_COLS = 18


@njit(inline="always", **JIT)
def _time_accel(P, i, t, use_d2):
    """:func:`time_accel` of trial ``i``."""
    return time_accel(P[i, D2_AMP], P[i, D2_OMEGA], P[i, D2_PHASE], t, use_d2)


@njit(inline="always", **JIT)
def _stage(P, i, t, y, v, th, w, sn, cs, ui, active, a_d2, use_fu1, use_fu2, pushed, cart):
    """``(y_ddot, theta_ddot)`` of trial ``i`` at one RK4 stage (``sn``, ``cs``: sin and cos of ``th``;
    ``a_d2``: the scenario's time term at ``t``, :func:`_time_accel`).

    The scenario's accelerations are :func:`scenario_accel`'s (flags: the terms non-zero in some
    trial).  A push ``Q = (F, F lever cos th)`` on the bob (``(F, 0)`` on the cart) during
    ``[t0, t1)`` adds ``M(q)^-1 Q``.
    """
    if cart:  # the batch's kind, decided once per step (a loop invariant: the cart-pole's stage stays short)
        f1, f2, b1, q = terms_sc(P[i, ML], P[i, INERTIA], P[i, MM_INERTIA], P[i, MLMLG], P[i, MMMLG], sn, cs, w)
    else:
        f1, f2, b1, q = family_terms(int(P[i, KIND]), P[i, ML], P[i, INERTIA], P[i, MM_INERTIA], P[i, MLMLG],
                                     P[i, MMMLG], y, v, th, w, sn, cs)
    a = f1 + b1 * ui
    b = f2 - q * ui
    if active:
        ay, ath = state_accel(P[i, D1], P[i, FU1], P[i, FU2], a_d2, y, v, th, use_fu1, use_fu2)
        a = a + ay
        b = b + ath
    if pushed and P[i, PUSH_F] != 0.0 and P[i, PUSH_T0] <= t < P[i, PUSH_T1]:
        qy = P[i, PUSH_F]
        qth = qy * P[i, LEVER] * cs if P[i, PUSH_BOB] != 0.0 else 0.0
        off = P[i, ML] * cs
        det = P[i, MT] * P[i, INERTIA] - off * off
        a = a + (P[i, INERTIA] * qy - off * qth) / det
        b = b + (P[i, MT] * qth - off * qy) / det
    return a, b


@njit(**JIT)
def rk4_step(P, X, u, t, dt, active, use_fu1, use_d2, use_fu2, pushed, S, C):
    """One classical RK4 step of eq. 14 for every trial, in place: the analytic plant's only step.

    ``P`` (N, :data:`N_PLANT_COLS`) per-trial constants (columns ``ML`` ...), ``X`` (4, N) the
    state ``(y, y_dot, theta, theta_dot)``, ``u`` (N,) held over the step, ``t = k dt``,
    ``S`` and ``C`` sin and cos of ``theta`` (the first stage's, shared with the law).
    The stages are :func:`_stage`, inlined by numba (a called helper measured 1.3-2x slower),
    at the times ``t, t + dt/2, t + dt/2, t + dt``.
    """
    h2 = 0.5 * dt
    k6 = dt / 6.0
    # one system per batch (plant_matrix): its kind read once (trial 0), a loop invariant below
    cart = X.shape[1] == 0 or P[0, KIND] == DYN_CARTPOLE
    timed = active and use_d2
    for i in range(X.shape[1]):
        y, v, th, w, ui = X[0, i], X[1, i], X[2, i], X[3, i], u[i]
        d_t = d_mid = d_end = 0.0
        if timed:  # the middle stages' time is the same: one sine for both
            d_t, d_mid = _time_accel(P, i, t, True), _time_accel(P, i, t + h2, True)
            d_end = _time_accel(P, i, t + dt, True)
        a1, b1 = _stage(P, i, t, y, v, th, w, S[i], C[i], ui, active, d_t, use_fu1, use_fu2, pushed, cart)
        v2, th2, w2 = v + h2 * a1, th + h2 * w, w + h2 * b1
        a2, b2 = _stage(P, i, t + h2, y + h2 * v, v2, th2, w2, math.sin(th2), math.cos(th2), ui,
                        active, d_mid, use_fu1, use_fu2, pushed, cart)
        v3, th3, w3 = v + h2 * a2, th + h2 * w2, w + h2 * b2
        a3, b3 = _stage(P, i, t + h2, y + h2 * v2, v3, th3, w3, math.sin(th3), math.cos(th3), ui,
                        active, d_mid, use_fu1, use_fu2, pushed, cart)
        v4, th4, w4 = v + dt * a3, th + dt * w3, w + dt * b3
        a4, b4 = _stage(P, i, t + dt, y + dt * v3, v4, th4, w4, math.sin(th4), math.cos(th4), ui,
                        active, d_end, use_fu1, use_fu2, pushed, cart)
        X[0, i] = y + k6 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        X[1, i] = v + k6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        X[2, i] = th + k6 * (w + 2.0 * w2 + 2.0 * w3 + w4)
        X[3, i] = w + k6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
