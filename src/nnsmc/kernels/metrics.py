"""The streaming metrics, row by row: the one definition behind :mod:`nnsmc.metrics` and the sweeps."""

from __future__ import annotations

from numba import njit

from .numeric import JIT, maximum


@njit(**JIT)
def _confirm(k0, dk, di, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start,
             last_out):
    """Entry ``j`` of ``y``, ``th``, ``u`` (row ``k = k0 + j dk`` of trial ``i = j di``) is finite:
    it enters the running metrics, for every ``j``.

    The one definition of the metrics of :mod:`nnsmc.metrics` (left Riemann sums, maxima, the
    settling row), accumulated row by row: row ``k - 1`` enters the sums once row ``k`` is known
    finite (the last finite row's force is never applied).  The body is written in the loop, not
    in a function called per entry: a per-entry call with the eleven arrays measured 68 ns an
    entry against 7 (numba's reference counts of the arrays, kept where the body branches).
    """
    for j in range(y.shape[0]):
        k = k0 + j * dk
        i = j * di
        if k >= 1:  # row k-1 is not the last finite row: it enters the sums
            p0, p1, up = prev[0, i], prev[1, i], prev[2, i]
            s1[0, i] = s1[0, i] + p0
            s1[1, i] = s1[1, i] + p1
            s2[0, i] = s2[0, i] + p0 * p0
            s2[1, i] = s2[1, i] + p1 * p1
            s2[2, i] = s2[2, i] + up * up
            u_max[i] = maximum(u_max[i], abs(up))
            if k >= 2:
                tv[i] = tv[i] + abs(up - u_prev2[i])
            u_prev2[i] = up
        ey = abs(y[j] - yd)
        a = abs(th[j])
        prev[0, i], prev[1, i], prev[2, i] = ey, a, u[j]
        theta_max[i] = maximum(theta_max[i], a)
        if k >= late_start[i]:
            late_max[i] = maximum(late_max[i], ey)
        if ey > band:
            last_out[i] = k


@njit(**JIT)
def confirm(k, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out):
    """Row ``k`` is finite for every active trial (:func:`_confirm`, entry ``i`` = trial ``i``): a sweep's step."""
    _confirm(k, 0, 1, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out)


@njit(**JIT)
def confirm_rows(k0, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start,
                 last_out):
    """Rows ``k0 .. k0 + len(y) - 1`` of one trial (:func:`_confirm`, entry ``j`` = row ``k0 + j``): a single
    run's trajectory."""
    _confirm(k0, 1, 0, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start,
             last_out)
