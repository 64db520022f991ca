"""The compiled closed loops: a sweep's MuJoCo groups (:func:`run_steps`), a sweep's analytic chunk
(:func:`run_batch`) and ``nnsmc run``'s one trial on either plant (:func:`run_one`), each step in the
order of the Python loop it replaces.

They stop with one of the codes below when Python must take over (a state to check, a bad force,
MuJoCo's time stuck or a warning), and the Python loop goes on from there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .analytic import rk4_step
from .laws import law, law_one
from .metrics import confirm
from .native import mujoco_prepare, native_call2, native_call4, step_all, time_advanced
from .numeric import JIT, all_finite, sincos, state_ok


# how run_steps stopped (the engine's loop goes on from there)
RANGE_DONE = 0  # reached k_end: nothing is pending
STATE_CHECK = 1  # some trial may fail at step k (non-finite, theta or rail limit): Python runs step k
BAD_FORCE = 2  # the law gave a non-finite force at step k; its output is in `unew`, the law's state is updated
TIME_STUCK = 3  # MuJoCo did not advance some trial's time in step k - 1 (`bad` says which)
WARNED = 4  # MuJoCo counted a warning in step k - 1 (run_one: nnsmc run's plant names it)


@njit(**JIT)
def _control_and_confirm(k, t, control_every, kind, LP, sc, pc, V1, V2, M2, A, y, v, th, w, S, C, u, unew,
                         row, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out):
    """A batch's step between its state check and its plant step, the same for either plant: sin/cos
    of ``th`` into ``S``, ``C``, the law every ``control_every`` steps (into ``u``), the metrics row
    ``row``.  False when the law's force is not finite (it is in ``unew``, the law's state updated)."""
    sincos(th, S, C)
    if k % control_every == 0:
        law(kind, LP, sc, pc, V1, V2, M2, A, t, y, v, th, w, S, C, unew)
        if not all_finite(unew):
            return False
        for j in range(u.shape[0]):
            u[j] = unew[j]
    confirm(row, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out)
    return True


@njit(**JIT)
def run_steps(fns, mp, dp, ids, every, st, cq, qpos, qvel, qa, qp, time, ctrl, when, timed, spec_in, spec_out, last_time,
              bad, k0, k_end, control_every, dt, th_lim, rail, u, unew,
              kind, P, sc, pc, V1, V2, M2, A,
              rows0, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out):
    """Steps ``k0 .. k_end - 1`` of the engine's loop for one group; returns ``(k, how)``.

    Each step is the Python loop's, in its order: read the state (the actuated joint at
    column ``qa`` of ``qpos`` and ``qvel``, the passive one at ``qp``), check it
    (:func:`state_ok`), then :func:`_control_and_confirm` (sin/cos, the law every
    ``control_every`` steps, its finiteness, the metrics row ``rows0 + k - k0``), the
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
        if not _control_and_confirm(k, k * dt, control_every, kind, P, sc, pc, V1, V2, M2, A, y, v, th, w, S, C,
                                    u, unew, rows0 + k - k0, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max,
                                    late_max, late_start, last_out):
            return k, BAD_FORCE
        mujoco_prepare(ids, every, ctrl, when, u, k * dt, timed)
        step_all(fns, mp, dp, ids, every, n, cq, st, spec_in, spec_out)
        if not time_advanced(ids, every, time, last_time, bad):
            return k + 1, TIME_STUCK
    return k_end, RANGE_DONE


@njit(**JIT)
def run_batch(P, X, active, use_fu1, use_d2, use_fu2, pushed, k0, k_end, control_every, dt, th_lim, rail, u, unew,
              kind, LP, sc, pc, V1, V2, M2, A,
              rows0, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out):
    """Steps ``k0 .. k_end - 1`` of the engine's loop for the analytic plant's trials; returns ``(k, how)``.

    Each step is the Python loop's (:func:`nnsmc.sweep.engine.simulate_batch`), in its order:
    the state (the rows of ``X``), its check (:func:`state_ok`), :func:`_control_and_confirm`
    (the same as :func:`run_steps`'), and :func:`rk4_step` with the forces held.  ``how`` is
    :data:`RANGE_DONE`, :data:`STATE_CHECK` or :data:`BAD_FORCE` (the law's output at step ``k``
    is in ``unew``, its state updated); steps ``k0 .. k - 1`` are complete.
    """
    n = u.shape[0]
    S, C = np.empty(n), np.empty(n)
    y, v, th, w = X[0], X[1], X[2], X[3]  # views: rk4_step steps X in place
    for k in range(k0, k_end):
        if not state_ok(y, v, th, w, th_lim, rail):
            return k, STATE_CHECK
        t = k * dt
        if not _control_and_confirm(k, t, control_every, kind, LP, sc, pc, V1, V2, M2, A, y, v, th, w, S, C,
                                    u, unew, rows0 + k - k0, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max,
                                    late_max, late_start, last_out):
            return k, BAD_FORCE
        rk4_step(P, X, u, t, dt, active, use_fu1, use_d2, use_fu2, pushed, S, C)
    return k_end, RANGE_DONE


@njit(**JIT)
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
