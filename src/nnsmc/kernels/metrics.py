"""The streaming metrics, row by row: the one definition behind :mod:`nnsmc.metrics` and the sweeps."""

from __future__ import annotations

from numba import njit

from .numeric import JIT, maximum


@njit(inline="always", **JIT)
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
        u_max[i] = maximum(u_max[i], abs(up))
        if k >= 2:
            tv[i] = tv[i] + abs(up - u_prev2[i])
        u_prev2[i] = up
    ey = abs(y - yd)
    a = abs(th)
    prev[0, i], prev[1, i], prev[2, i] = ey, a, u
    theta_max[i] = maximum(theta_max[i], a)
    if k >= late_start[i]:
        late_max[i] = maximum(late_max[i], ey)
    if ey > band:
        last_out[i] = k


@njit(**JIT)
def confirm(k, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out):
    """Row ``k`` is finite for every active trial (:func:`_confirm` of each): a sweep's step."""
    for i in range(y.shape[0]):
        _confirm(k, i, y[i], th[i], u[i], yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max,
                 late_start, last_out)


@njit(**JIT)
def confirm_rows(k0, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start,
                 last_out):
    """Rows ``k0 .. k0 + len(y) - 1`` of one trial (:func:`_confirm` of each): a single run's trajectory."""
    for j in range(y.shape[0]):
        _confirm(k0 + j, 0, y[j], th[j], u[j], yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max,
                 late_start, last_out)
