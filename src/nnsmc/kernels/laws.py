"""Every control law, compiled once and driven alike by a batch of trials and by one run.

Each law is a function of one trial (``_smc``, ``_iansmc``, ...), inlined into two drivers:
:func:`law`, the loop over a batch's trials (a sweep), and its one-trial entry (``smc_one``
...: the controller of ``nnsmc run``, which also returns the signals; :func:`law_one`
dispatches to them), so a sweep trial and its single run compute the same forces.  A law's
parameter vector ``P`` has named slots (:data:`SMC_P`, :data:`IANSMC_P`, ...:
``P[IANSMC_P.eta1]``), which the controllers fill by name (:func:`law_params`).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .dynamics import equivalent_control
from .numeric import JIT, clip, maximum, sign


# Each law is written once, as a function of one trial (``_smc`` ...), inlined into two drivers:
# :func:`law`, the loop over a batch's trials (a sweep), and ``smc_one`` ..., which the scalar
# controller of nnsmc run (and :func:`law_one`, its compiled stretches) calls for its one trial
# and which returns the force and the controller's signals (its trajectory.csv columns).


@njit(**JIT)
def sine_force(amplitude, omega, t):
    """``u = amplitude sin(omega t)``: the open-loop validation input."""
    return amplitude * math.sin(omega * t)


@njit(inline="always", **JIT)
def _rbf_phi(diff, sg):
    """A Gaussian node's activation ``exp(-diff^2 / sigma^2)`` (eq. 15), ``diff = s - m``."""
    return math.exp(-diff * diff / (sg * sg))


@njit(inline="always", **JIT)
def _rbf_grads(p, diff, sg):
    """``(d phi / d m, d phi / d sigma)`` of a node with activation ``p`` (eq. 24-25)."""
    w2 = sg * sg
    return p * 2.0 * diff / w2, p * 2.0 * diff * diff / (w2 * sg)


@njit(**JIT)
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


@njit(inline="always", **JIT)
def _values(sc, pc):
    """The surface's constants ``sc`` (5) and the nominal plant's ``pc`` (6) as tuples.

    A law's per-trial function is inlined into a loop; an array handed to it costs numba's
    reference counting (atomic operations) at every trial where the function branches, a tuple
    costs nothing: the batched smc law measured 24 ns a trial with the arrays, 12.5 with tuples, iansmc 88 and 76.
    """
    return (sc[0], sc[1], sc[2], sc[3], sc[4]), (pc[0], pc[1], pc[2], pc[3], pc[4], pc[5])


@njit(inline="always", **JIT)
def _three(a):
    return a[0], a[1], a[2]


@njit(inline="always", **JIT)
def _four(a):
    return a[0], a[1], a[2], a[3]


@njit(inline="always", **JIT)
def _smc(sc, pc, y, v, th, w, sn, cs, neg_eta, phi, use_sign, u_max):
    """``u = ueq - eta sw(S) / g_S`` (eq. 13), limited to ``u_max`` (inf: none); returns ``(u, S, ueq, usw)``.

    ``sc = (c1, c2, alpha1, alpha2, yd)``, ``pc`` the nominal plant's 5 constants
    (:meth:`nnsmc.model.PlantConstants.row`), ``sn``, ``cs`` sin and cos of ``th``.
    """
    s, ueq, gs = equivalent_control(sc[0], sc[1], sc[2], sc[3], sc[4], pc, y, v, th, w, sn, cs)
    sw = sign(s) if use_sign else clip(s / phi, -1.0, 1.0)
    usw = neg_eta * sw / gs
    return clip(ueq + usw, -u_max, u_max), s, ueq, usw


@njit(**JIT)
def smc_one(sc, pc, y, v, th, w, neg_eta, phi, use_sign, u_max):
    """:func:`_smc` of one trial."""
    sv, pv = _values(sc, pc)
    return _smc(sv, pv, y, v, th, w, math.sin(th), math.cos(th), neg_eta, phi, use_sign, u_max)


@njit(inline="always", **JIT)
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
    sw = sign(s) if use_sign else clip(s / phi, -1.0, 1.0)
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
            sigma[i, j] = maximum(sg + g * eta3 * wold * ds, sigma_min)
    return clip(u, -u_max, u_max), s, ueq, usw, psi


@njit(**JIT)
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
    sv, pv = _values(sc, pc)
    u, s, ueq, usw, psi = _iansmc(sv, pv, y, v, th, w, math.sin(th), math.cos(th), neg_eta, phi, use_sign, u_max,
                                  eta1, eta2, eta3, sign_dt, sigma_min, W, m, sigma, 0, np.empty(k))
    return u, s, ueq, usw, psi, math.sqrt(ww), ms / k, ss / k


@njit(inline="always", **JIT)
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
    sw = sign(s) if use_sign else clip(s / phi, -1.0, 1.0)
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


@njit(**JIT)
def nnsmc_one(sc, pc, y, v, th, w, neg_K, phi, use_sign, dt, gamma, scale, centres, w2, started, W, prev, prev_phi,
              model_target=False):
    """:func:`_nnsmc` of one trial (``W``, ``prev_phi`` (1, k), ``prev`` (1, 4)); its signals add ``|W|``
    after the update."""
    sv, pv = _values(sc, pc)
    u, s, ueq, acc, usw = _nnsmc(sv, pv, y, v, th, w, math.sin(th), math.cos(th), neg_K, phi, use_sign, dt, gamma,
                                 _three(scale), centres, w2, started, W, prev, prev_phi, 0, np.empty(W.shape[1]),
                                 model_target)
    ww = 0.0
    for j in range(W.shape[1]):
        ww = ww + W[0, j] * W[0, j]
    return u, s, ueq, acc, usw, math.sqrt(ww)


@njit(inline="always", **JIT)
def _lqr(K, yd, e_max, y, v, th, w, u_max, q, r, dt, cost, i):
    """``u = -K e`` with the position error clipped to ``e_max`` (inf: none), and the running cost
    ``cost[i, 0] += dt/2 (e' Q e + r u^2)`` of trial ``i``; returns ``(u, cost, u_raw)``."""
    e0 = y - yd
    ec = clip(e0, -e_max, e_max)
    u_raw = -(K[0] * ec + K[1] * v + K[2] * th + K[3] * w)
    u = clip(u_raw, -u_max, u_max)
    cost[i, 0] = cost[i, 0] + 0.5 * dt * (q[0] * e0 * e0 + q[1] * v * v + q[2] * th * th + q[3] * w * w + r * u * u)
    return u, cost[i, 0], u_raw


@njit(**JIT)
def lqr_one(K, yd, e_max, y, v, th, w, u_max, q, r, dt, cost):
    """:func:`_lqr` of one trial (``cost`` (1, 1))."""
    return _lqr(_four(K), yd, e_max, y, v, th, w, u_max, _four(q), r, dt, cost, 0)


@njit(inline="always", **JIT)
def _stsmc(sc, pc, y, v, th, w, sn, cs, neg_k1, k2, dt, u_max, wint, i):
    """Super-twisting on the hierarchical surface for trial ``i``; the integrator ``wint[i, 0]`` in place
    (held while the force is limited).  Returns ``(u, S, ueq, w, u_raw)`` (``w`` before its update)."""
    s, ueq, gs = equivalent_control(sc[0], sc[1], sc[2], sc[3], sc[4], pc, y, v, th, w, sn, cs)
    sg = sign(s)
    wi = wint[i, 0]
    u_raw = ueq + (neg_k1 * math.sqrt(abs(s)) * sg + wi) / gs
    u = clip(u_raw, -u_max, u_max)
    if u == u_raw:
        wint[i, 0] = wi - k2 * sg * dt
    return u, s, ueq, wi, u_raw


@njit(**JIT)
def stsmc_one(sc, pc, y, v, th, w, neg_k1, k2, dt, u_max, wint):
    """:func:`_stsmc` of one trial (``wint`` (1, 1))."""
    sv, pv = _values(sc, pc)
    return _stsmc(sv, pv, y, v, th, w, math.sin(th), math.cos(th), neg_k1, k2, dt, u_max, wint, 0)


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


# Each law's parameters read from its P, once for the batch (:func:`law`) and the one trial (:func:`law_one`).
@njit(inline="always", **JIT)
def _smc_p(P):
    q = SMC_P
    return P[q.neg_eta], P[q.phi], P[q.use_sign] != 0.0, P[q.u_max]


@njit(inline="always", **JIT)
def _iansmc_p(P):
    q = IANSMC_P
    return (P[q.neg_eta], P[q.phi], P[q.use_sign] != 0.0, P[q.u_max], P[q.eta1], P[q.eta2], P[q.eta3],
            P[q.sign_dt], P[q.sigma_min])


@njit(inline="always", **JIT)
def _nnsmc_p(P):
    q = NNSMC_P
    return (P[q.neg_K], P[q.phi], P[q.use_sign] != 0.0, P[q.dt], P[q.gamma], P[q.started] != 0.0,
            P[q.model_target] != 0.0)


@njit(inline="always", **JIT)
def _lqr_p(P):
    q = LQR_P
    return P[q.yd], P[q.e_max], P[q.u_max], P[q.r], P[q.dt]


@njit(inline="always", **JIT)
def _stsmc_p(P):
    q = STSMC_P
    return P[q.neg_k1], P[q.k2], P[q.dt], P[q.u_max]


@njit(**JIT)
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
        sv, pv = _values(sc, pc)
        for i in range(n):
            out[i] = _smc(sv, pv, y[i], v[i], th[i], w[i], S[i], C[i], neg_eta, phi, use_sign, u_max)[0]
    elif kind == LAW_IANSMC:
        neg_eta, phi, use_sign, u_max, eta1, eta2, eta3, sign_dt, sigma_min = _iansmc_p(P)
        sv, pv = _values(sc, pc)
        scratch = np.empty(A[0].shape[1])
        for i in range(n):
            out[i] = _iansmc(sv, pv, y[i], v[i], th[i], w[i], S[i], C[i], neg_eta, phi, use_sign, u_max, eta1, eta2,
                             eta3, sign_dt, sigma_min, A[0], A[1], A[2], i, scratch)[0]
    elif kind == LAW_NNSMC:
        neg_K, phi, use_sign, dt, gamma, started, model_target = _nnsmc_p(P)
        sv, pv = _values(sc, pc)
        zv = _three(V1)
        scratch = np.empty(A[0].shape[1])
        for i in range(n):
            out[i] = _nnsmc(sv, pv, y[i], v[i], th[i], w[i], S[i], C[i], neg_K, phi, use_sign, dt, gamma, zv, M2, V2,
                            started, A[0], A[1], A[2], i, scratch, model_target)[0]
    elif kind == LAW_LQR:
        yd, e_max, u_max, r, dt = _lqr_p(P)
        kv, qv = _four(V1), _four(V2)
        for i in range(n):
            out[i] = _lqr(kv, yd, e_max, y[i], v[i], th[i], w[i], u_max, qv, r, dt, A[0], i)[0]
    else:  # LAW_STSMC
        neg_k1, k2, dt, u_max = _stsmc_p(P)
        sv, pv = _values(sc, pc)
        for i in range(n):
            out[i] = _stsmc(sv, pv, y[i], v[i], th[i], w[i], S[i], C[i], neg_k1, k2, dt, u_max, A[0], i)[0]


@njit(**JIT)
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
