"""Each system's dynamics and the equivalent control, compiled: eq. 2-3 and eq. 8 written once.

``(f1, f2, b1, q)`` with ``x2_dot = f1 + b1 u`` and ``x4_dot = f2 - q u`` (``q = -b2``) of the
cart-pole (:func:`terms`, :func:`terms_sc`: docs/paper.md §2) and of the other systems of the
family (:func:`family_terms`: docs/systems/), by a system kind ``DYN_*``; and the hierarchical
surface's ``(S, ueq, g_S)`` on a nominal plant's constants (:func:`equivalent_control`).
"""

from __future__ import annotations

import math

from numba import njit

from .numeric import JIT


# which closed-form dynamics a system's constants are for (each system module's DYNAMICS):
# the cart-pole's (and the crane's, the cart-pole with gravity reversed), the Furuta pendulum's and the
# two-link mechanism's with the shoulder (pendubot) or the elbow (acrobot) actuated
DYN_CARTPOLE, DYN_FURUTA, DYN_PENDUBOT, DYN_ACROBOT = range(4)
# a nominal plant's constants as the laws take them (``pc``): the system's 5 constants, then its DYN_ kind
N_PC = 6
PC_KIND = 5


@njit(**JIT)
def terms(ml, inertia, mm_inertia, mlmlg, mmmlg, th, w):
    """``(f1, f2, b1, q = -b2)`` of eq. 2-3 (docs/paper.md §2), the one definition
    (:func:`nnsmc.model.terms` calls it), from the plant's products ``ml .. mmmlg``."""
    return terms_sc(ml, inertia, mm_inertia, mlmlg, mmmlg, math.sin(th), math.cos(th), w)


@njit(**JIT)
def terms_sc(ml, inertia, mm_inertia, mlmlg, mmmlg, s, c, w):
    """:func:`terms` with ``s = sin(theta)`` and ``c = cos(theta)`` given."""
    mlc = ml * c
    det = mm_inertia - mlc * mlc
    cent = ml * w * w * s
    f1 = (inertia * cent - mlmlg * s * c) / det
    f2 = (mmmlg * s - mlc * cent) / det
    return f1, f2, inertia / det, mlc / det


# --- the other systems' closed forms (derived in docs/systems/; each system module says which) ---
@njit(**JIT)
def _inverse_terms(m11, m12, m22, h1, h2):
    """``(f1, f2, b1, q)`` of ``M qdd + h = (u, 0)`` (the first coordinate actuated), ``q = -b2``."""
    det = m11 * m22 - m12 * m12
    return (m12 * h2 - m22 * h1) / det, (m12 * h1 - m11 * h2) / det, m22 / det, m12 / det


@njit(**JIT)
def _furuta_terms(j0, jp, k, gm, phi, phi_dot, sn, cs, w):
    """The Furuta pendulum (docs/systems/furuta.md): ``x = (phi, phi_dot, theta, theta_dot)``,
    ``M = [[j0 + jp sin^2, -k cos], [-k cos, jp]]``, ``h = (2 jp sin cos phi_dot w + k sin w^2,
    -jp sin cos phi_dot^2 - gm sin)`` (``jp`` the pendulum's inertia about its pivot, ``k = m_p L_r l_p``,
    ``gm = m_p g l_p``)."""
    sc = sn * cs
    h1 = 2.0 * jp * sc * phi_dot * w + k * sn * w * w
    h2 = -jp * sc * phi_dot * phi_dot - gm * sn
    return _inverse_terms(j0 + jp * sn * sn, -k * cs, jp, h1, h2)


@njit(**JIT)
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


@njit(**JIT)
def system_terms(kind, k0, k1, k2, k3, k4, y, v, th, w, sn, cs):
    """``(f1, f2, b1, q = -b2)`` of the system ``kind`` (``DYN_*``) with constants ``k0 .. k4`` at
    ``x = (y, v, th, w)``: ``x2_dot = f1 + b1 u``, ``x4_dot = f2 - q u``.  ``sn``, ``cs``: sin and cos
    of ``th``.  The cart-pole's is :func:`terms_sc` itself (its bits unchanged), the others
    :func:`family_terms`.  The entry for Python (:meth:`nnsmc.systems.System.terms`); the compiled
    steps branch once on the kind and call the two directly (:func:`pc_terms`, :func:`_stage`):
    a four-way branch inside every stage measured 20 % slower batched analytic steps."""
    if kind == DYN_CARTPOLE:
        return terms_sc(k0, k1, k2, k3, k4, sn, cs, w)
    return family_terms(kind, k0, k1, k2, k3, k4, y, v, th, w, sn, cs)


@njit(**JIT)
def family_terms(kind, k0, k1, k2, k3, k4, y, v, th, w, sn, cs):
    """:func:`system_terms` of the Furuta pendulum and the two-link mechanisms."""
    if kind == DYN_FURUTA:
        return _furuta_terms(k0, k1, k2, k3, y, v, sn, cs, w)
    if kind == DYN_PENDUBOT:
        return _twolink_terms(k0, k1, k2, k3, k4, y, v, th, w, sn, cs, True)
    # DYN_ACROBOT: x = (q2, q2_dot, q1, q1_dot), the elbow actuated
    return _twolink_terms(k0, k1, k2, k3, k4, th, w, y, v, math.sin(y), math.cos(y), False)


@njit(inline="always", **JIT)
def pc_terms(pc, y, v, th, w, sn, cs):
    """:func:`system_terms` of a nominal plant's constants ``pc`` (:data:`N_PC`)."""
    if pc[PC_KIND] == DYN_CARTPOLE:  # compared as a float: no conversion on the cart-pole's path
        return terms_sc(pc[0], pc[1], pc[2], pc[3], pc[4], sn, cs, w)
    return family_terms(int(pc[PC_KIND]), pc[0], pc[1], pc[2], pc[3], pc[4], y, v, th, w, sn, cs)


@njit(**JIT)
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
