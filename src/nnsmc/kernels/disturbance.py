"""The scenario's disturbance accelerations (eq. 14), compiled once for every plant.

:func:`scenario_accel` is what the analytic RK4 adds at each of its stages
(:mod:`nnsmc.kernels.analytic`) and what MuJoCo's disturbance callback adds at each of its
stages (:mod:`nnsmc.plants.mujoco_disturbance`), in two parts, the time's and the state's;
:func:`equivalent_along` recomputes a run's true equivalent control with them.
"""

from __future__ import annotations

import math

from numba import njit

from .dynamics import equivalent_control
from .numeric import JIT


@njit(**JIT)
def scenario_accel(d1, d2_amp, d2_omega, d2_phase, fu1, fu2, t, y, yv, th, use_fu1, use_d2, use_fu2):
    """``(a_y, a_theta)`` of eq. 14, the arithmetic of :meth:`nnsmc.scenarios.Scenario.accel`.

    The one compiled definition: the batched analytic plant (:func:`nnsmc.kernels.rk4_step`)
    and MuJoCo's disturbance callback (:mod:`nnsmc.plants.mujoco_disturbance`) both call its
    two parts, the time's term (:func:`time_accel`) and the state's (:func:`state_accel`).
    A term whose ``use_*`` flag is off has a zero gain and is left out (adding an exact zero
    changes nothing for a finite state; it saves a sin or cos).
    """
    return state_accel(d1, fu1, fu2, time_accel(d2_amp, d2_omega, d2_phase, t, use_d2), y, yv, th, use_fu1, use_fu2)


@njit(inline="always", **JIT)
def time_accel(d2_amp, d2_omega, d2_phase, t, use_d2):
    """The unmatched sine ``d2 = amp sin(omega t + phase)`` on theta_ddot (0 when not ``use_d2``).

    Its own function because it depends on the time alone: RK4's two middle stages share
    theirs (the same ``t + dt/2``, so the same bits, one sine fewer a step).
    """
    if use_d2:
        return d2_amp * math.sin(d2_omega * t + d2_phase)
    return 0.0


@njit(inline="always", **JIT)
def state_accel(d1, fu1, fu2, a_d2, y, yv, th, use_fu1, use_fu2):
    """``(a_y, a_theta)`` of eq. 14 given the time's term ``a_d2``: ``d1 + fu1 y cos y`` and
    ``a_d2 + fu2 theta cos y_dot``."""
    a_y = d1
    if use_fu1:
        a_y = d1 + fu1 * y * math.cos(y)
    a_th = a_d2
    if use_fu2:
        a_th = a_th + fu2 * th * math.cos(yv)
    return a_y, a_th


@njit(**JIT)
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
