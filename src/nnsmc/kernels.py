"""The compiled core: every plant step, law, disturbance term and streaming metric, written once.

Each piece is a numba function (``cache=True``: the machine code is written once
next to this file, later processes load it), driven alike by a single run and a
sweep:

* the plant: :func:`terms` (eq. 2-3), :func:`equivalent_control` (eq. 8),
  :func:`scenario_accel` (eq. 14) and :func:`rk4_step`, a loop over any number of
  trials; ``nnsmc run``'s analytic plant is that loop for one trial
  (:mod:`nnsmc.plants.analytic`), and MuJoCo's disturbance callback calls
  :func:`scenario_accel` too (:mod:`nnsmc.plants.mujoco_disturbance`);
* each control law as one function of one trial (``_smc``, ``_iansmc``, ...),
  inlined into :func:`law` (every trial of a batch: a sweep) and into its one-trial
  entry (``smc_one``, ...: the controller of ``nnsmc run``, which also gets the
  signals; :func:`law_one` dispatches to them), so a sweep trial and its single run
  compute the same forces; a law's parameter vector ``P`` has named slots
  (:data:`SMC_P`, :data:`IANSMC_P`, ...: ``P[IANSMC_P.eta1]``), which the controllers
  fill by name (:func:`law_params`);
* the streaming metrics (:func:`confirm`) and the checks;
* the compiled closed loops: a sweep's MuJoCo groups (:func:`step_all`, :func:`law`,
  :func:`run_steps`) and ``nnsmc run``'s one trial on either plant (:func:`run_one`);
  :mod:`nnsmc.plants.mujoco_native` says how MuJoCo's own C functions are reached.
  They are here, next to the laws they call, because numba checks a cached function's
  own file only when it decides whether the cache is stale.

Looping in compiled code replaced the ~100-150 numpy calls per step that the
vectorised sweep needed (each ~1-2 µs whatever the batch size): per MuJoCo step
of 256 trials the work between the steps fell from 230-310 µs to 60-120 µs of
CPU (BENCHMARKS.md, docs/sweeps.md §9).  The arithmetic is numba's default
(strict IEEE, no fast-math, no contraction into FMA); ``sin``, ``cos`` and ``exp``
are libm's.  numpy semantics are kept where they matter for a bad value:
``x / 0`` gives inf or NaN (``error_model="numpy"``), ``sign(NaN)`` and the clips
propagate NaN, so a non-finite force is caught by the loop.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

_JIT = dict(cache=True, nogil=True, error_model="numpy")  # x / 0 gives inf or NaN, as numpy

# which closed-form dynamics a system's constants are for (each system module's DYNAMICS):
# the cart-pole's (and the crane's, the cart-pole with gravity reversed), the Furuta pendulum's and the
# two-link mechanism's with the shoulder (pendubot) or the elbow (acrobot) actuated
DYN_CARTPOLE, DYN_FURUTA, DYN_PENDUBOT, DYN_ACROBOT = range(4)
# a nominal plant's constants as the laws take them (``pc``): the system's 5 constants, then its DYN_ kind
N_PC = 6
PC_KIND = 5

# columns of the analytic plant's per-trial parameter matrix (BatchAnalyticPlant.P): the system's
# 5 constants (named after the cart-pole's products), the scenario, the push (cart-pole kinds) and the kind
(ML, INERTIA, MM_INERTIA, MLMLG, MMMLG, D1, D2_AMP, D2_OMEGA, D2_PHASE, FU1, FU2,
 MT, PUSH_F, PUSH_T0, PUSH_T1, PUSH_BOB, LEVER, KIND) = range(18)
N_PLANT_COLS = 18


@njit(**_JIT)
def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x  # 0.0 (or -0.0) and NaN, as numpy's sign


@njit(**_JIT)
def _clip(x, lo, hi):
    """``minimum(maximum(x, lo), hi)`` of numpy: NaN passes through."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(**_JIT)
def _max(a, b):
    """numpy's ``maximum``: NaN wins."""
    if a != a or a >= b:
        return a
    return b


@njit(**_JIT)
def terms(ml, inertia, mm_inertia, mlmlg, mmmlg, th, w):
    """``(f1, f2, b1, q = -b2)`` of eq. 2-3 (docs/paper.md §2), the one definition
    (:func:`nnsmc.model.terms` calls it), from the plant's products ``ml .. mmmlg``."""
    return terms_sc(ml, inertia, mm_inertia, mlmlg, mmmlg, math.sin(th), math.cos(th), w)


@njit(**_JIT)
def terms_sc(ml, inertia, mm_inertia, mlmlg, mmmlg, s, c, w):
    """:func:`terms` with ``s = sin(theta)`` and ``c = cos(theta)`` given."""
    mlc = ml * c
    det = mm_inertia - mlc * mlc
    cent = ml * w * w * s
    f1 = (inertia * cent - mlmlg * s * c) / det
    f2 = (mmmlg * s - mlc * cent) / det
    return f1, f2, inertia / det, mlc / det


# --- the other systems' closed forms (derived in docs/systems/; each system module says which) ---
@njit(**_JIT)
def _inverse_terms(m11, m12, m22, h1, h2):
    """``(f1, f2, b1, q)`` of ``M qdd + h = (u, 0)`` (the first coordinate actuated), ``q = -b2``."""
    det = m11 * m22 - m12 * m12
    return (m12 * h2 - m22 * h1) / det, (m12 * h1 - m11 * h2) / det, m22 / det, m12 / det


@njit(**_JIT)
def _furuta_terms(j0, jp, k, gm, phi, phi_dot, sn, cs, w):
    """The Furuta pendulum (docs/systems/furuta.md): ``x = (phi, phi_dot, theta, theta_dot)``,
    ``M = [[j0 + jp sin^2, -k cos], [-k cos, jp]]``, ``h = (2 jp sin cos phi_dot w + k sin w^2,
    -jp sin cos phi_dot^2 - gm sin)`` (``jp`` the pendulum's inertia about its pivot, ``k = m_p L_r l_p``,
    ``gm = m_p g l_p``)."""
    sc = sn * cs
    h1 = 2.0 * jp * sc * phi_dot * w + k * sn * w * w
    h2 = -jp * sc * phi_dot * phi_dot - gm * sn
    return _inverse_terms(j0 + jp * sn * sn, -k * cs, jp, h1, h2)


@njit(**_JIT)
def _twolink_terms(t1, t2, t3, t4, t5, q1, q1d, q2, q2d, s2, c2, shoulder):
    """The two-link mechanism (docs/systems/twolink.md) with Spong's constants ``t1 .. t5``
    (gravity folded into ``t4``, ``t5``): ``M = [[t1 + t2 + 2 t3 cos q2, t2 + t3 cos q2], [., t2]]``,
    ``h = (-t3 sin q2 (2 q1d q2d + q2d^2) - t4 sin q1 - t5 sin(q1 + q2), t3 sin q2 q1d^2 - t5 sin(q1 + q2))``.
    ``shoulder``: the shoulder is actuated (pendubot, ``x = (q1, q1d, q2, q2d)``), else the elbow
    (acrobot, ``x = (q2, q2d, q1, q1d)``)."""
    g12 = t5 * math.sin(q1 + q2)
    h1 = -t3 * s2 * (2.0 * q1d * q2d + q2d * q2d) - t4 * math.sin(q1) - g12
    h2 = t3 * s2 * q1d * q1d - g12
    m11 = t1 + t2 + 2.0 * t3 * c2
    m12 = t2 + t3 * c2
    if shoulder:
        return _inverse_terms(m11, m12, t2, h1, h2)
    return _inverse_terms(t2, m12, m11, h2, h1)  # rows and columns swapped: the elbow's row first


@njit(**_JIT)
def system_terms(kind, k0, k1, k2, k3, k4, y, v, th, w, sn, cs):
    """``(f1, f2, b1, q = -b2)`` of the system ``kind`` (``DYN_*``) with constants ``k0 .. k4`` at
    ``x = (y, v, th, w)``: ``x2_dot = f1 + b1 u``, ``x4_dot = f2 - q u``.  ``sn``, ``cs``: sin and cos
    of ``th``.  The cart-pole's is :func:`terms_sc` itself (its bits unchanged), the others
    :func:`_family_terms`.  The entry for Python (:meth:`nnsmc.systems.System.terms`); the compiled
    steps branch once on the kind and call the two directly (:func:`pc_terms`, :func:`_stage`):
    a four-way branch inside every stage measured 20 % slower batched analytic steps."""
    if kind == DYN_CARTPOLE:
        return terms_sc(k0, k1, k2, k3, k4, sn, cs, w)
    return _family_terms(kind, k0, k1, k2, k3, k4, y, v, th, w, sn, cs)


@njit(**_JIT)
def _family_terms(kind, k0, k1, k2, k3, k4, y, v, th, w, sn, cs):
    """:func:`system_terms` of the Furuta pendulum and the two-link mechanisms."""
    if kind == DYN_FURUTA:
        return _furuta_terms(k0, k1, k2, k3, y, v, sn, cs, w)
    if kind == DYN_PENDUBOT:
        return _twolink_terms(k0, k1, k2, k3, k4, y, v, th, w, sn, cs, True)
    # DYN_ACROBOT: x = (q2, q2_dot, q1, q1_dot), the elbow actuated
    return _twolink_terms(k0, k1, k2, k3, k4, th, w, y, v, math.sin(y), math.cos(y), False)


@njit(inline="always", **_JIT)
def pc_terms(pc, y, v, th, w, sn, cs):
    """:func:`system_terms` of a nominal plant's constants ``pc`` (:data:`N_PC`)."""
    if pc[PC_KIND] == DYN_CARTPOLE:  # compared as a float: no conversion on the cart-pole's path
        return terms_sc(pc[0], pc[1], pc[2], pc[3], pc[4], sn, cs, w)
    return _family_terms(int(pc[PC_KIND]), pc[0], pc[1], pc[2], pc[3], pc[4], y, v, th, w, sn, cs)


@njit(**_JIT)
def equivalent_control(c1, c2, a1, a2, yd, pc, y, v, th, w, sn, cs, ay=0.0, ath=0.0):
    """``(S, ueq, g_S)`` of the hierarchical surface (eq. 4-8) on the nominal plant ``pc``.

    ``S = a1 (c1 (y - yd) + v) + a2 (c2 th + w)``, ``g_S = a1 b1 + a2 b2`` and
    ``ueq = -(a1 (c1 v + f1 + ay) + a2 (c2 w + f2 + ath)) / g_S`` (``sn``, ``cs``: sin and
    cos of ``th``; ``ay``, ``ath``: accelerations added to eq. 2, zero for a controller,
    which knows none).  The one definition of eq. 8: the laws and :meth:`nnsmc.surface.Surface.equivalent`.
    """
    f1, f2, b1, q = pc_terms(pc, y, v, th, w, sn, cs)
    s = a1 * (c1 * (y - yd) + v) + a2 * (c2 * th + w)
    gs = a1 * b1 - a2 * q  # a1 b1 + a2 b2, bit for bit
    ueq = -(a1 * (c1 * v + f1 + ay) + a2 * (c2 * w + f2 + ath)) / gs
    return s, ueq, gs


@njit(**_JIT)
def equivalent_along(c1, c2, a1, a2, yd, pc, d1, d2_amp, d2_omega, d2_phase, fu1, fu2, use_fu1, use_d2, use_fu2,
                     rows, out):
    """:func:`equivalent_control`'s ``ueq`` with the scenario's accelerations (:func:`scenario_accel`)
    at each row ``(t, y, v, th, w)`` of ``rows`` into ``out``, up to the first non-finite angle
    (the rest of ``out`` is left as it is): what the equivalent control of a run really was."""
    for k in range(rows.shape[0]):
        t, y, v, th, w = rows[k, 0], rows[k, 1], rows[k, 2], rows[k, 3], rows[k, 4]
        if not math.isfinite(th):
            break
        ay, ath = scenario_accel(d1, d2_amp, d2_omega, d2_phase, fu1, fu2, t, y, v, th, use_fu1, use_d2, use_fu2)
        out[k] = equivalent_control(c1, c2, a1, a2, yd, pc, y, v, th, w, math.sin(th), math.cos(th), ay, ath)[1]


# --- the scenario's disturbances (eq. 14) -----------------------------------------------
@njit(**_JIT)
def scenario_accel(d1, d2_amp, d2_omega, d2_phase, fu1, fu2, t, y, yv, th, use_fu1, use_d2, use_fu2):
    """``(a_y, a_theta)`` of eq. 14, the arithmetic of :meth:`nnsmc.scenarios.Scenario.accel`.

    The one compiled definition: the batched analytic plant (:func:`_accel`) and MuJoCo's
    disturbance callback (:mod:`nnsmc.plants.mujoco_disturbance`) both call it.  A term
    whose ``use_*`` flag is off has a zero gain and is left out (adding an exact zero
    changes nothing for a finite state; it saves a sin or cos).
    """
    a_y = d1
    if use_fu1:
        a_y = d1 + fu1 * y * math.cos(y)
    a_th = 0.0
    if use_d2:
        a_th = d2_amp * math.sin(d2_omega * t + d2_phase)
    if use_fu2:
        a_th = a_th + fu2 * th * math.cos(yv)
    return a_y, a_th


# --- the analytic plant ----------------------------------------------------------------
@njit(**_JIT)
def _accel(P, i, t, y, yv, th, use_fu1, use_d2, use_fu2):
    """:func:`scenario_accel` of trial ``i`` (flags: the terms non-zero in some trial)."""
    return scenario_accel(P[i, D1], P[i, D2_AMP], P[i, D2_OMEGA], P[i, D2_PHASE], P[i, FU1], P[i, FU2],
                          t, y, yv, th, use_fu1, use_d2, use_fu2)


@njit(inline="always", **_JIT)
def _stage(P, i, t, y, v, th, w, sn, cs, ui, active, use_fu1, use_d2, use_fu2, pushed, cart):
    """``(y_ddot, theta_ddot)`` of trial ``i`` at one RK4 stage (``sn``, ``cs``: sin and cos of ``th``).

    A push ``Q = (F, F lever cos th)`` on the bob (``(F, 0)`` on the cart) during
    ``[t0, t1)`` adds ``M(q)^-1 Q``.
    """
    if cart:  # the batch's kind, decided once per step (a loop invariant: the cart-pole's stage stays short)
        f1, f2, b1, q = terms_sc(P[i, ML], P[i, INERTIA], P[i, MM_INERTIA], P[i, MLMLG], P[i, MMMLG], sn, cs, w)
    else:
        f1, f2, b1, q = _family_terms(int(P[i, KIND]), P[i, ML], P[i, INERTIA], P[i, MM_INERTIA], P[i, MLMLG],
                                      P[i, MMMLG], y, v, th, w, sn, cs)
    a = f1 + b1 * ui
    b = f2 - q * ui
    if active:
        ay, ath = _accel(P, i, t, y, v, th, use_fu1, use_d2, use_fu2)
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


@njit(**_JIT)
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
    for i in range(X.shape[1]):
        y, v, th, w, ui = X[0, i], X[1, i], X[2, i], X[3, i], u[i]
        a1, b1 = _stage(P, i, t, y, v, th, w, S[i], C[i], ui, active, use_fu1, use_d2, use_fu2, pushed, cart)
        v2, th2, w2 = v + h2 * a1, th + h2 * w, w + h2 * b1
        a2, b2 = _stage(P, i, t + h2, y + h2 * v, v2, th2, w2, math.sin(th2), math.cos(th2), ui,
                        active, use_fu1, use_d2, use_fu2, pushed, cart)
        v3, th3, w3 = v + h2 * a2, th + h2 * w2, w + h2 * b2
        a3, b3 = _stage(P, i, t + h2, y + h2 * v2, v3, th3, w3, math.sin(th3), math.cos(th3), ui,
                        active, use_fu1, use_d2, use_fu2, pushed, cart)
        v4, th4, w4 = v + dt * a3, th + dt * w3, w + dt * b3
        a4, b4 = _stage(P, i, t + dt, y + dt * v3, v4, th4, w4, math.sin(th4), math.cos(th4), ui,
                        active, use_fu1, use_d2, use_fu2, pushed, cart)
        X[0, i] = y + k6 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        X[1, i] = v + k6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        X[2, i] = th + k6 * (w + 2.0 * w2 + 2.0 * w3 + w4)
        X[3, i] = w + k6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)


@njit(**_JIT)
def sincos(th, S, C):
    """``S = sin(th)``, ``C = cos(th)`` (libm's, as :mod:`math` and numpy's)."""
    for i in range(th.shape[0]):
        S[i] = math.sin(th[i])
        C[i] = math.cos(th[i])


@njit(**_JIT)
def state_ok(y, v, th, w, th_lim, rail):
    """True when every trial is finite with ``|theta| <= th_lim`` and ``|y| <= rail``."""
    for i in range(y.shape[0]):
        if not (math.isfinite(y[i] + v[i] + th[i] + w[i]) and abs(th[i]) <= th_lim and abs(y[i]) <= rail):
            return False
    return True


@njit(**_JIT)
def all_finite(u):
    for i in range(u.shape[0]):
        if not math.isfinite(u[i]):
            return False
    return True


# --- the MuJoCo batch's inputs -------------------------------------------------------------
@njit(**_JIT)
def mujoco_prepare(ids, every, ctrl, when, u, t, timed):
    """Write the force of every active simulation (rows ``ids[j]``, or ``j`` if ``every``) and,
    if ``timed``, its time ``t = k dt``: the disturbance callback then evaluates the scenario
    at the analytic plant's stage times (:mod:`nnsmc.plants.mujoco_disturbance`)."""
    for j in range(u.shape[0]):
        r = j if every else ids[j]
        ctrl[r, 0] = u[j]
        if timed:
            when[r, 0] = t


# --- controllers ----------------------------------------------------------------------
# Each law is written once, as a function of one trial (``_smc`` ...), inlined into two drivers:
# :func:`law`, the loop over a batch's trials (a sweep), and ``smc_one`` ..., which the scalar
# controller of nnsmc run (and :func:`law_one`, its compiled stretches) calls for its one trial
# and which returns the force and the controller's signals (its trajectory.csv columns).

@njit(**_JIT)
def sine_force(amplitude, omega, t):
    """``u = amplitude sin(omega t)``: the open-loop validation input."""
    return amplitude * math.sin(omega * t)


@njit(inline="always", **_JIT)
def _rbf_phi(diff, sg):
    """A Gaussian node's activation ``exp(-diff^2 / sigma^2)`` (eq. 15), ``diff = s - m``."""
    return math.exp(-diff * diff / (sg * sg))


@njit(inline="always", **_JIT)
def _rbf_grads(p, diff, sg):
    """``(d phi / d m, d phi / d sigma)`` of a node with activation ``p`` (eq. 24-25)."""
    w2 = sg * sg
    return p * 2.0 * diff / w2, p * 2.0 * diff * diff / (w2 * sg)


@njit(**_JIT)
def rbf_scalar(s, m, sigma, phi, dm, ds):
    """Activations and gradients of a scalar-input RBF network (eq. 15, 24-25), into ``phi, dm, ds``.

    ``phi_j = exp(-(s - m_j)^2 / sigma_j^2)``, ``d phi_j / d m_j = phi_j 2 (s - m_j) / sigma_j^2``,
    ``d phi_j / d sigma_j = phi_j 2 (s - m_j)^2 / sigma_j^3``.
    """
    for j in range(m.shape[0]):
        diff = s - m[j]
        p = _rbf_phi(diff, sigma[j])
        phi[j] = p
        dm[j], ds[j] = _rbf_grads(p, diff, sigma[j])


@njit(inline="always", **_JIT)
def _smc(sc, pc, y, v, th, w, sn, cs, neg_eta, phi, use_sign, u_max):
    """``u = ueq - eta sw(S) / g_S`` (eq. 13), limited to ``u_max`` (inf: none); returns ``(u, S, ueq, usw)``.

    ``sc = (c1, c2, alpha1, alpha2, yd)``, ``pc`` the nominal plant's 5 constants
    (:meth:`nnsmc.model.PlantConstants.row`), ``sn``, ``cs`` sin and cos of ``th``.
    """
    s, ueq, gs = equivalent_control(sc[0], sc[1], sc[2], sc[3], sc[4], pc, y, v, th, w, sn, cs)
    sw = _sign(s) if use_sign else _clip(s / phi, -1.0, 1.0)
    usw = neg_eta * sw / gs
    return _clip(ueq + usw, -u_max, u_max), s, ueq, usw


@njit(**_JIT)
def smc_one(sc, pc, y, v, th, w, neg_eta, phi, use_sign, u_max):
    """:func:`_smc` of one trial."""
    return _smc(sc, pc, y, v, th, w, math.sin(th), math.cos(th), neg_eta, phi, use_sign, u_max)


@njit(inline="always", **_JIT)
def _iansmc(sc, pc, y, v, th, w, sn, cs, neg_eta, phi, use_sign, u_max, eta1, eta2, eta3, sign_dt, sigma_min,
            W, m, sigma, i, phi_now):
    """eq. 18-22 with the explicit-Euler adaptation of eq. 29 for trial ``i``: row ``i`` of ``W``, ``m``,
    ``sigma`` (N, k) in place (``phi_now``: scratch).  Returns ``(u, S, ueq, usw, psi_bar)``.

    The activations and gradients are :func:`rbf_scalar`'s (:func:`_rbf_phi`, :func:`_rbf_grads`).
    """
    k = W.shape[1]
    s, ueq, gs = equivalent_control(sc[0], sc[1], sc[2], sc[3], sc[4], pc, y, v, th, w, sn, cs)
    psi = 0.0
    for j in range(k):
        diff = s - m[i, j]
        p = _rbf_phi(diff, sigma[i, j])
        phi_now[j] = p
        psi = W[i, j] * p if j == 0 else psi + W[i, j] * p
    sw = _sign(s) if use_sign else _clip(s / phi, -1.0, 1.0)
    usw = neg_eta * sw / gs
    u = ueq - psi / gs + usw
    g = sign_dt * s
    for j in range(k):  # every update from the old W, m, sigma
        diff = s - m[i, j]
        sg = sigma[i, j]
        p = phi_now[j]
        dm, ds = _rbf_grads(p, diff, sg)
        wold = W[i, j]
        W[i, j] = wold + g * eta1 * p
        if eta2 != 0.0:
            m[i, j] = m[i, j] + g * eta2 * wold * dm
        if eta3 != 0.0:
            sigma[i, j] = _max(sg + g * eta3 * wold * ds, sigma_min)
    return _clip(u, -u_max, u_max), s, ueq, usw, psi


@njit(**_JIT)
def iansmc_one(sc, pc, y, v, th, w, neg_eta, phi, use_sign, u_max, eta1, eta2, eta3, sign_dt, sigma_min,
               W, m, sigma):
    """:func:`_iansmc` of one trial (``W``, ``m``, ``sigma`` (1, k)); its signals add the network before
    its update: ``|W|``, mean ``m``, mean ``sigma``."""
    k = W.shape[1]
    ww, ms, ss = 0.0, 0.0, 0.0
    for j in range(k):
        ww = ww + W[0, j] * W[0, j]
        ms = ms + m[0, j]
        ss = ss + sigma[0, j]
    u, s, ueq, usw, psi = _iansmc(sc, pc, y, v, th, w, math.sin(th), math.cos(th), neg_eta, phi, use_sign, u_max,
                                  eta1, eta2, eta3, sign_dt, sigma_min, W, m, sigma, 0, np.empty(k))
    return u, s, ueq, usw, psi, math.sqrt(ww), ms / k, ss / k


@njit(inline="always", **_JIT)
def _nnsmc(sc, pc, y, v, th, w, sn, cs, neg_K, phi, use_sign, dt, gamma, scale, centres, w2, started,
           W, prev, prev_phi, i, phi_now, model_target=False):
    """eq. 32-36 with the NLMS rule of docs/design.md §6 for trial ``i``: row ``i`` of ``W``, ``prev_phi``
    (N, k) and ``prev`` (N, 4: ``S, u, g_S, phi·phi`` of the previous step) in place (``phi_now``: scratch).
    ``model_target``: the target is the nominal model's ``ueq`` at this step (the paper's Fig. 14
    read literally), not the one measured from the last step's change of S.

    Returns ``(u, S, ueq, ueq_nn, usw)``: ``ueq`` is the nominal model's, never applied.
    """
    k = W.shape[1]
    s, ueq, gs = equivalent_control(sc[0], sc[1], sc[2], sc[3], sc[4], pc, y, v, th, w, sn, cs)
    z0, z1, z2 = v * scale[0], th * scale[1], w * scale[2]
    for j in range(k):
        d0 = z0 - centres[j, 0]
        d1 = z1 - centres[j, 1]
        d2 = z2 - centres[j, 2]
        phi_now[j] = math.exp(-(d0 * d0 + d1 * d1 + d2 * d2) / w2[j])
    sgn = 1.0 if gs > 0 else -1.0
    sw = _sign(s) if use_sign else _clip(s / phi, -1.0, 1.0)
    usw = neg_K * sw * sgn
    if model_target:
        acc = W[i, 0] * phi_now[0]
        pp = phi_now[0] * phi_now[0]
        for j in range(1, k):
            acc = acc + W[i, j] * phi_now[j]
            pp = pp + phi_now[j] * phi_now[j]
        gain = gamma * (ueq - acc) / (pp + 1e-9)
        for j in range(k):
            W[i, j] = W[i, j] + gain * phi_now[j]
    elif started:
        target = prev[i, 1] - (s - prev[i, 0]) / (dt * prev[i, 2])
        acc = W[i, 0] * prev_phi[i, 0]
        for j in range(1, k):
            acc = acc + W[i, j] * prev_phi[i, j]
        gain = gamma * (target - acc) / (prev[i, 3] + 1e-9)
        for j in range(k):
            W[i, j] = W[i, j] + gain * prev_phi[i, j]
    acc = W[i, 0] * phi_now[0]
    pp = phi_now[0] * phi_now[0]
    for j in range(1, k):
        acc = acc + W[i, j] * phi_now[j]
        pp = pp + phi_now[j] * phi_now[j]
    u = acc + usw
    prev[i, 0], prev[i, 1], prev[i, 2], prev[i, 3] = s, u, gs, pp
    for j in range(k):
        prev_phi[i, j] = phi_now[j]
    return u, s, ueq, acc, usw


@njit(**_JIT)
def nnsmc_one(sc, pc, y, v, th, w, neg_K, phi, use_sign, dt, gamma, scale, centres, w2, started, W, prev, prev_phi,
              model_target=False):
    """:func:`_nnsmc` of one trial (``W``, ``prev_phi`` (1, k), ``prev`` (1, 4)); its signals add ``|W|``
    after the update."""
    u, s, ueq, acc, usw = _nnsmc(sc, pc, y, v, th, w, math.sin(th), math.cos(th), neg_K, phi, use_sign, dt, gamma,
                                 scale, centres, w2, started, W, prev, prev_phi, 0, np.empty(W.shape[1]),
                                 model_target)
    ww = 0.0
    for j in range(W.shape[1]):
        ww = ww + W[0, j] * W[0, j]
    return u, s, ueq, acc, usw, math.sqrt(ww)


@njit(inline="always", **_JIT)
def _lqr(K, yd, e_max, y, v, th, w, u_max, q, r, dt, cost, i):
    """``u = -K e`` with the position error clipped to ``e_max`` (inf: none), and the running cost
    ``cost[i, 0] += dt/2 (e' Q e + r u^2)`` of trial ``i``; returns ``(u, cost, u_raw)``."""
    e0 = y - yd
    ec = _clip(e0, -e_max, e_max)
    u_raw = -(K[0] * ec + K[1] * v + K[2] * th + K[3] * w)
    u = _clip(u_raw, -u_max, u_max)
    cost[i, 0] = cost[i, 0] + 0.5 * dt * (q[0] * e0 * e0 + q[1] * v * v + q[2] * th * th + q[3] * w * w + r * u * u)
    return u, cost[i, 0], u_raw


@njit(**_JIT)
def lqr_one(K, yd, e_max, y, v, th, w, u_max, q, r, dt, cost):
    """:func:`_lqr` of one trial (``cost`` (1, 1))."""
    return _lqr(K, yd, e_max, y, v, th, w, u_max, q, r, dt, cost, 0)


@njit(inline="always", **_JIT)
def _stsmc(sc, pc, y, v, th, w, sn, cs, neg_k1, k2, dt, u_max, wint, i):
    """Super-twisting on the hierarchical surface for trial ``i``; the integrator ``wint[i, 0]`` in place
    (held while the force is limited).  Returns ``(u, S, ueq, w, u_raw)`` (``w`` before its update)."""
    s, ueq, gs = equivalent_control(sc[0], sc[1], sc[2], sc[3], sc[4], pc, y, v, th, w, sn, cs)
    sg = _sign(s)
    wi = wint[i, 0]
    u_raw = ueq + (neg_k1 * math.sqrt(abs(s)) * sg + wi) / gs
    u = _clip(u_raw, -u_max, u_max)
    if u == u_raw:
        wint[i, 0] = wi - k2 * sg * dt
    return u, s, ueq, wi, u_raw


@njit(**_JIT)
def stsmc_one(sc, pc, y, v, th, w, neg_k1, k2, dt, u_max, wint):
    """:func:`_stsmc` of one trial (``wint`` (1, 1))."""
    return _stsmc(sc, pc, y, v, th, w, math.sin(th), math.cos(th), neg_k1, k2, dt, u_max, wint, 0)


# --- streaming metrics ---------------------------------------------------------------------
@njit(inline="always", **_JIT)
def _confirm(k, i, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out):
    """Row ``k`` of trial ``i`` (state ``y``, ``th``, force ``u``) is finite: it enters the running metrics.

    The one definition of the metrics of :mod:`nnsmc.metrics` (left Riemann sums, maxima, the
    settling row), accumulated row by row: row ``k - 1`` enters the sums once row ``k`` is known
    finite (the last finite row's force is never applied).
    """
    if k >= 1:  # row k-1 is not the last finite row: it enters the sums
        p0, p1, up = prev[0, i], prev[1, i], prev[2, i]
        s1[0, i] = s1[0, i] + p0
        s1[1, i] = s1[1, i] + p1
        s2[0, i] = s2[0, i] + p0 * p0
        s2[1, i] = s2[1, i] + p1 * p1
        s2[2, i] = s2[2, i] + up * up
        u_max[i] = _max(u_max[i], abs(up))
        if k >= 2:
            tv[i] = tv[i] + abs(up - u_prev2[i])
        u_prev2[i] = up
    ey = abs(y - yd)
    a = abs(th)
    prev[0, i], prev[1, i], prev[2, i] = ey, a, u
    theta_max[i] = _max(theta_max[i], a)
    if k >= late_start[i]:
        late_max[i] = _max(late_max[i], ey)
    if ey > band:
        last_out[i] = k


@njit(**_JIT)
def confirm(k, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out):
    """Row ``k`` is finite for every active trial (:func:`_confirm` of each): a sweep's step."""
    for i in range(y.shape[0]):
        _confirm(k, i, y[i], th[i], u[i], yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max,
                 late_start, last_out)


@njit(**_JIT)
def confirm_rows(k0, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start,
                 last_out):
    """Rows ``k0 .. k0 + len(y) - 1`` of one trial (:func:`_confirm` of each): a single run's trajectory."""
    for j in range(y.shape[0]):
        _confirm(k0 + j, 0, y[j], th[j], u[j], yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max,
                 late_start, last_out)


@njit(**_JIT)
def time_advanced(ids, every, time, last_time, bad):
    """MuJoCo advanced every active simulation's time (a reset sends it back to 0).

    ``bad[j]`` is set for simulation ``ids[j]`` (row ``j`` if ``every``) whose time did
    not grow; ``last_time`` takes the new times.  Returns True when none is bad.
    """
    ok = True
    for j in range(bad.shape[0]):
        r = j if every else ids[j]
        t = time[r]
        b = not (t > last_time[r])
        bad[j] = b
        if b:
            ok = False
        last_time[r] = t
    return ok


# --- the MuJoCo plant's compiled loop (nnsmc.plants.mujoco_native says why) ------------------
# how run_steps stopped (the engine's loop goes on from there)
RANGE_DONE = 0  # reached k_end: nothing is pending
STATE_CHECK = 1  # some trial may fail at step k (non-finite, theta or rail limit): Python runs step k
BAD_FORCE = 2  # the law gave a non-finite force at step k; its output is in `unew`, the law's state is updated
TIME_STUCK = 3  # MuJoCo did not advance some trial's time in step k - 1 (`bad` says which)
WARNED = 4  # MuJoCo counted a warning in step k - 1 (run_one: nnsmc run's plant names it)

# law kinds of :func:`law` (BatchController.fast)
LAW_NONE, LAW_SINE, LAW_SMC, LAW_IANSMC, LAW_NNSMC, LAW_LQR, LAW_STSMC = range(7)


def _slots(name: str, names: tuple[str, ...]) -> tuple:
    """The named slots of a law's parameter vector ``P``: ``SLOTS.phi`` is phi's index (a compile-time constant)."""
    return namedtuple(name, names)(*range(len(names)))


# Each law's parameters by name: what a controller's ``law_spec`` writes (:func:`law_params`) and
# :func:`law` and :func:`law_one` read, one layout for both.
SINE_P = _slots("SineP", ("amplitude", "omega"))
SMC_P = _slots("SmcP", ("neg_eta", "phi", "use_sign", "u_max"))
IANSMC_P = _slots("IansmcP", SMC_P._fields + ("eta1", "eta2", "eta3", "sign_dt", "sigma_min"))
NNSMC_P = _slots("NnsmcP", ("neg_K", "phi", "use_sign", "dt", "gamma", "started", "model_target"))
LQR_P = _slots("LqrP", ("yd", "e_max", "u_max", "r", "dt"))
STSMC_P = _slots("StsmcP", ("neg_k1", "k2", "dt", "u_max"))
LAW_P = (_slots("NoneP", ()), SINE_P, SMC_P, IANSMC_P, NNSMC_P, LQR_P, STSMC_P)  # by law kind


def law_params(kind: int, **values: float) -> np.ndarray:
    """The parameter vector ``P`` of a law of ``kind`` from its named values (every slot, no other name)."""
    names = LAW_P[kind]._fields
    if set(values) != set(names):
        raise ValueError(f"law {kind}: parameters {sorted(values)} are not its slots {list(names)}")
    return np.array([float(values[n]) for n in names])


@intrinsic
def native_call2(typingctx, fn, a, b):
    """``fn(a, b)`` for a C function ``void fn(void*, void*)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [i64, i64]).as_pointer())
        builder.call(f, [args[1], args[2]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def native_call4(typingctx, fn, a, b, c, d):
    """``fn(a, b, c, (int) d)`` for a C function ``void fn(void*, void*, void*, int)``."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64, i32 = ir.IntType(64), ir.IntType(32)
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [i64, i64, i64, i32]).as_pointer())
        builder.call(f, [args[1], args[2], args[3], builder.trunc(args[4], i32)])
        return context.get_dummy_value()

    return sig, codegen


@njit(**_JIT)
def step_all(fns, mp, dp, ids, every, n, cq, st, spec_in, spec_out):
    """One ``mj_step`` of each active simulation: forces in from ``cq``, state out to ``st`` (rows)."""
    for j in range(n):
        r = j if every else ids[j]
        native_call4(fns[1], mp[r], dp[r], cq[r:].ctypes.data, spec_in)
        native_call2(fns[0], mp[r], dp[r])
        native_call4(fns[2], mp[r], dp[r], st[r:].ctypes.data, spec_out)


# Each law's parameters read from its P, once for the batch (:func:`law`) and the one trial (:func:`law_one`).
@njit(inline="always", **_JIT)
def _smc_p(P):
    q = SMC_P
    return P[q.neg_eta], P[q.phi], P[q.use_sign] != 0.0, P[q.u_max]


@njit(inline="always", **_JIT)
def _iansmc_p(P):
    q = IANSMC_P
    return (P[q.neg_eta], P[q.phi], P[q.use_sign] != 0.0, P[q.u_max], P[q.eta1], P[q.eta2], P[q.eta3],
            P[q.sign_dt], P[q.sigma_min])


@njit(inline="always", **_JIT)
def _nnsmc_p(P):
    q = NNSMC_P
    return (P[q.neg_K], P[q.phi], P[q.use_sign] != 0.0, P[q.dt], P[q.gamma], P[q.started] != 0.0,
            P[q.model_target] != 0.0)


@njit(inline="always", **_JIT)
def _lqr_p(P):
    q = LQR_P
    return P[q.yd], P[q.e_max], P[q.u_max], P[q.r], P[q.dt]


@njit(inline="always", **_JIT)
def _stsmc_p(P):
    q = STSMC_P
    return P[q.neg_k1], P[q.k2], P[q.dt], P[q.u_max]


@njit(**_JIT)
def law(kind, P, sc, pc, V1, V2, M2, A, t, y, v, th, w, S, C, out):
    """The force of every active trial under the law ``kind`` (a controller's ``fast()`` arguments):
    the per-trial function of each law (``_smc`` ...) for trial ``i``, its state row ``i`` of ``A``.

    ``S``, ``C``: sin and cos of ``th`` (shared with the analytic plant).  The same functions as
    the one-trial entries (:func:`law_one`), so a batch's forces and states are its single runs'.
    """
    n = out.shape[0]
    if kind == LAW_NONE:
        for i in range(n):
            out[i] = 0.0
    elif kind == LAW_SINE:
        f = sine_force(P[SINE_P.amplitude], P[SINE_P.omega], t)
        for i in range(n):
            out[i] = f
    elif kind == LAW_SMC:
        neg_eta, phi, use_sign, u_max = _smc_p(P)
        for i in range(n):
            out[i] = _smc(sc, pc, y[i], v[i], th[i], w[i], S[i], C[i], neg_eta, phi, use_sign, u_max)[0]
    elif kind == LAW_IANSMC:
        neg_eta, phi, use_sign, u_max, eta1, eta2, eta3, sign_dt, sigma_min = _iansmc_p(P)
        scratch = np.empty(A[0].shape[1])
        for i in range(n):
            out[i] = _iansmc(sc, pc, y[i], v[i], th[i], w[i], S[i], C[i], neg_eta, phi, use_sign, u_max, eta1, eta2,
                             eta3, sign_dt, sigma_min, A[0], A[1], A[2], i, scratch)[0]
    elif kind == LAW_NNSMC:
        neg_K, phi, use_sign, dt, gamma, started, model_target = _nnsmc_p(P)
        scratch = np.empty(A[0].shape[1])
        for i in range(n):
            out[i] = _nnsmc(sc, pc, y[i], v[i], th[i], w[i], S[i], C[i], neg_K, phi, use_sign, dt, gamma, V1, M2, V2,
                            started, A[0], A[1], A[2], i, scratch, model_target)[0]
    elif kind == LAW_LQR:
        yd, e_max, u_max, r, dt = _lqr_p(P)
        for i in range(n):
            out[i] = _lqr(V1, yd, e_max, y[i], v[i], th[i], w[i], u_max, V2, r, dt, A[0], i)[0]
    else:  # LAW_STSMC
        neg_k1, k2, dt, u_max = _stsmc_p(P)
        for i in range(n):
            out[i] = _stsmc(sc, pc, y[i], v[i], th[i], w[i], S[i], C[i], neg_k1, k2, dt, u_max, A[0], i)[0]


@njit(**_JIT)
def run_steps(fns, mp, dp, ids, every, st, cq, qpos, qvel, qa, qp, time, ctrl, when, timed, spec_in, spec_out, last_time,
              bad, k0, k_end, control_every, dt, th_lim, rail, u, unew,
              kind, P, sc, pc, V1, V2, M2, A,
              rows0, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out):
    """Steps ``k0 .. k_end - 1`` of the engine's loop for one group; returns ``(k, how)``.

    Each step is the Python loop's, in its order: read the state (the actuated joint at
    column ``qa`` of ``qpos`` and ``qvel``, the passive one at ``qp``), check it
    (:func:`state_ok`), sin/cos, the law every ``control_every`` steps, its
    finiteness, the metrics row (:func:`confirm`, row ``rows0 + k - k0``), the
    force and time (:func:`mujoco_prepare`), :func:`step_all` and MuJoCo's time
    check.  ``how`` is one of :data:`RANGE_DONE`, :data:`STATE_CHECK`,
    :data:`BAD_FORCE`, :data:`TIME_STUCK`; steps ``k0 .. k - 1`` are complete.
    """
    n = u.shape[0]
    y, v, th, w = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    S, C = np.empty(n), np.empty(n)
    for k in range(k0, k_end):
        for j in range(n):
            r = j if every else ids[j]
            y[j], th[j] = qpos[r, qa], qpos[r, qp]
            v[j], w[j] = qvel[r, qa], qvel[r, qp]
        if not state_ok(y, v, th, w, th_lim, rail):
            return k, STATE_CHECK
        sincos(th, S, C)
        if k % control_every == 0:
            law(kind, P, sc, pc, V1, V2, M2, A, k * dt, y, v, th, w, S, C, unew)
            if not all_finite(unew):
                return k, BAD_FORCE
            for j in range(n):
                u[j] = unew[j]
        confirm(rows0 + k - k0, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max,
                late_start, last_out)
        mujoco_prepare(ids, every, ctrl, when, u, k * dt, timed)
        step_all(fns, mp, dp, ids, every, n, cq, st, spec_in, spec_out)
        if not time_advanced(ids, every, time, last_time, bad):
            return k + 1, TIME_STUCK
    return k_end, RANGE_DONE


# --- nnsmc run's compiled loop: the engine for one trial --------------------------------
@njit(**_JIT)
def law_one(kind, P, sc, pc, V1, V2, M2, A, t, y, v, th, w, sig):
    """One trial's force under the law ``kind`` (a controller's ``fast()``), its signals into ``sig``.

    The very one-trial entries (``smc_one`` ...) that the controllers of ``nnsmc run`` call,
    with the arguments of :func:`law`, so a compiled stretch and a Python step give the same bits.
    """
    if kind == LAW_NONE:
        return 0.0
    if kind == LAW_SINE:
        return sine_force(P[SINE_P.amplitude], P[SINE_P.omega], t)
    if kind == LAW_SMC:
        neg_eta, phi, use_sign, u_max = _smc_p(P)
        u, s0, s1, s2 = smc_one(sc, pc, y, v, th, w, neg_eta, phi, use_sign, u_max)
        sig[0], sig[1], sig[2] = s0, s1, s2
        return u
    if kind == LAW_IANSMC:
        neg_eta, phi, use_sign, u_max, eta1, eta2, eta3, sign_dt, sigma_min = _iansmc_p(P)
        u, s0, s1, s2, s3, s4, s5, s6 = iansmc_one(sc, pc, y, v, th, w, neg_eta, phi, use_sign, u_max, eta1, eta2,
                                                   eta3, sign_dt, sigma_min, A[0], A[1], A[2])
        sig[0], sig[1], sig[2], sig[3], sig[4], sig[5], sig[6] = s0, s1, s2, s3, s4, s5, s6
        return u
    if kind == LAW_NNSMC:
        neg_K, phi, use_sign, dt, gamma, started, model_target = _nnsmc_p(P)
        u, s0, s1, s2, s3, s4 = nnsmc_one(sc, pc, y, v, th, w, neg_K, phi, use_sign, dt, gamma, V1, M2, V2, started,
                                          A[0], A[1], A[2], model_target)
        sig[0], sig[1], sig[2], sig[3], sig[4] = s0, s1, s2, s3, s4
        return u
    if kind == LAW_LQR:
        yd, e_max, u_max, r, dt = _lqr_p(P)
        u, s0, s1 = lqr_one(V1, yd, e_max, y, v, th, w, u_max, V2, r, dt, A[0])
        sig[0], sig[1] = s0, s1
        return u
    neg_k1, k2, dt, u_max = _stsmc_p(P)  # LAW_STSMC
    u, s0, s1, s2, s3 = stsmc_one(sc, pc, y, v, th, w, neg_k1, k2, dt, u_max, A[0])
    sig[0], sig[1], sig[2], sig[3] = s0, s1, s2, s3
    return u


@njit(**_JIT)
def run_one(on_mujoco, fns, mp, dp, st, cq, spec_in, spec_out, timed, warn, qm,
            P, X, active, use_fu1, use_d2, use_fu2, pushed,
            k0, k_last, control_every, dt, th_lim, rail, u, sig,
            kind, LP, sc, pc, V1, V2, M2, A, rec):
    """Steps ``k0 .. k_last`` of :func:`nnsmc.runner.simulate` for its one trial; returns ``(k, how)``.

    Each step is the runner's, in its order: read the state, check it, the law
    (:func:`law_one`) every ``control_every`` steps, its finiteness, row ``k`` of
    ``rec`` (``t, y, y_dot, theta, theta_dot, u, signals``; ``sig`` holds the signals
    between the law's calls), then the plant's step with ``u[0]`` held:

    * ``on_mujoco``: one ``mj_step`` of the data ``dp[0]`` (its state row ``st[0]``:
      time, qpos, qvel; ``y, theta, y_dot, theta_dot`` at its columns ``qm``; the force, and the time ``k dt`` if ``timed``, from ``cq[0]``),
      MuJoCo's time must advance and its warning counts ``warn`` stay put;
    * else :func:`rk4_step` of the analytic trial ``P``, ``X`` (4, 1).

    ``how``: :data:`RANGE_DONE` (rows ``k0 .. k_last`` recorded, ``k = k_last + 1``),
    :data:`STATE_CHECK` (step ``k`` may fail: the runner's Python runs it), :data:`BAD_FORCE`
    (the law gave ``u[0]`` at step ``k``, not finite; its state and ``sig`` are updated),
    :data:`TIME_STUCK` or :data:`WARNED` (in the step to row ``k``).
    """
    n_sig = sig.shape[0]
    S, C = np.empty(1), np.empty(1)
    warned = 0
    for i in range(warn.shape[0]):
        warned += warn[i]
    for k in range(k0, k_last + 1):
        t = k * dt
        if on_mujoco:
            y, th, v, w = st[0, qm[0]], st[0, qm[1]], st[0, qm[2]], st[0, qm[3]]
        else:
            y, v, th, w = X[0, 0], X[1, 0], X[2, 0], X[3, 0]
        if not (math.isfinite(y + v + th + w) and abs(th) <= th_lim and abs(y) <= rail):
            return k, STATE_CHECK
        if k % control_every == 0:
            uk = law_one(kind, LP, sc, pc, V1, V2, M2, A, t, y, v, th, w, sig)
            u[0] = uk
            if not math.isfinite(uk):
                return k, BAD_FORCE
        rec[k, 0], rec[k, 1], rec[k, 2], rec[k, 3], rec[k, 4], rec[k, 5] = t, y, v, th, w, u[0]
        for j in range(n_sig):
            rec[k, 6 + j] = sig[j]
        if k == k_last:
            break
        if on_mujoco:
            before = st[0, 0]
            if timed:
                cq[0, 0], cq[0, 1] = t, u[0]
            else:
                cq[0, 0] = u[0]
            native_call4(fns[1], mp[0], dp[0], cq.ctypes.data, spec_in)
            native_call2(fns[0], mp[0], dp[0])
            native_call4(fns[2], mp[0], dp[0], st.ctypes.data, spec_out)
            if not st[0, 0] > before:
                return k + 1, TIME_STUCK
            now = 0
            for i in range(warn.shape[0]):
                now += warn[i]
            if now != warned:
                return k + 1, WARNED
        else:
            S[0], C[0] = math.sin(th), math.cos(th)
            rk4_step(P, X, u, t, dt, active, use_fu1, use_d2, use_fu2, pushed, S, C)
    return k_last + 1, RANGE_DONE
