"""The metrics of :func:`nnsmc.metrics.compute`, accumulated step by step for many trials.

Nothing of the trajectory is stored: a few arrays of one value per trial
(running sums, maxima, the previous row).  The definitions are those of
:mod:`nnsmc.metrics`, on the finite prefix of the run:

* rows ``0 .. last-1`` are the finite rows (``last`` = ``n_ok``); sums over
  ``ey[:-1]``, ``th[:-1]`` and the applied forces ``u[:-1]`` therefore take a
  row's values when the *next* row is confirmed finite;
* ``y_err_late_max`` is the maximum over the rows with
  ``t >= t[0] + (t[last-1] - t[0]) / 2``.  That threshold is only known when
  the run ends: the engine gives each trial its ``late_start`` row, which is
  exact for the runs that complete, and runs the trials that stopped early
  a second time with theirs (:mod:`nnsmc.sweep.engine`);
* ``settling_time_y`` from the last row outside the band.

The sums are sequential, where :func:`nnsmc.metrics.compute` uses numpy's
pairwise sums: they differ by rounding (relative ~1e-13 over 20 000 steps).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..metrics import METRIC_KEYS, SETTLING_BAND
from ..kernels import confirm

Arr = np.ndarray


def late_start_row(last: int, dt: float) -> int:
    """First row of the second half of a run with ``last`` finite rows (as ``metrics.compute``)."""
    if last <= 0:
        return 0
    t = np.arange(last) * dt
    return int(np.argmax(t >= t[0] + 0.5 * (t[-1] - t[0])))


class Accumulators:
    """Running metrics of the active trials (compacted with them by :meth:`take`).

    Parameters
    ----------
    late_start : (N,) int array
        Row from which ``y_err_late_max`` is taken, per trial.
    yd : float
        Target position.
    """

    # prev: (3, N) rows |y - yd|, |theta|, u of the last confirmed row; s1: (2, N) sums of
    # the first two (IAE); s2: (3, N) sums of their squares (ISE of y and theta, effort)
    ARRAYS = ("late_start", "late_max", "theta_max", "u_max", "last_out", "u_prev2", "tv")
    STACKED = ("prev", "s1", "s2")

    def __init__(self, late_start: Arr, yd: float) -> None:
        n = len(late_start)
        self.late_start = np.asarray(late_start, dtype=np.int64)
        self.yd = float(yd)
        self.band = SETTLING_BAND * abs(yd) if yd != 0 else SETTLING_BAND
        self.late_max = np.full(n, -np.inf)
        self.theta_max = np.full(n, -np.inf)
        self.u_max = np.zeros(n)
        self.last_out = np.full(n, -1, dtype=np.int64)
        self.u_prev2 = np.zeros(n)
        self.tv = np.zeros(n)
        self.prev = np.zeros((3, n))
        self.s1 = np.zeros((2, n))
        self.s2 = np.zeros((3, n))
        self.rows = 0  # rows confirmed so far (the same for every active trial)

    def take(self, keep: Arr) -> None:
        for name in self.ARRAYS:
            setattr(self, name, getattr(self, name)[keep])
        for name in self.STACKED:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:, keep]))

    def confirm(self, y: Arr, th: Arr, u: Arr) -> None:
        """Row ``self.rows`` is finite (state and force) for every active trial (one compiled pass)."""
        confirm(self.rows, y, th, u, self.yd, self.band, self.prev, self.s1, self.s2, self.u_max, self.u_prev2,
                self.tv, self.theta_max, self.late_max, self.late_start, self.last_out)
        self.rows += 1

    def finish(self, sel: Arr, dt: float, diverged: bool) -> list[dict[str, Any]]:
        """Metric dicts (keys of :data:`nnsmc.metrics.METRIC_KEYS` but ``diverged``, ``t_fail``)
        of the active trials ``sel`` (indices), ending after ``self.rows`` finite rows."""
        last = self.rows
        out = []
        for i in np.asarray(sel).tolist():
            if last == 0:
                out.append({k: None for k in METRIC_KEYS if k not in ("diverged", "t_fail")})
                continue
            if last > 1:
                sums = {"iae_y": float(self.s1[0, i]) * dt, "iae_theta": float(self.s1[1, i]) * dt,
                        "ise_y": float(self.s2[0, i]) * dt, "ise_theta": float(self.s2[1, i]) * dt,
                        "effort": float(self.s2[2, i]) * dt}
                duration = float((last - 1) * dt - 0.0)
                chat = float(self.tv[i]) / duration if last - 1 > 1 else 0.0
                umax = float(self.u_max[i])
            else:
                sums = {name: 0.0 for name in ("iae_y", "iae_theta", "ise_y", "ise_theta", "effort")}
                chat = 0.0
                umax = abs(float(self.prev[2, i]))
            lo = int(self.last_out[i])
            if diverged:
                settling = None
            elif lo < 0:
                settling = 0.0
            elif lo == last - 1:
                settling = None
            else:
                settling = float((lo + 1) * dt)
            m = {
                "y_err_final": float(self.prev[0, i]),
                "y_err_late_max": float(self.late_max[i]),
                "theta_max": float(self.theta_max[i]),
                "settling_time_y": settling,
                **sums,
                "u_max": umax,
                "chattering": chat,
            }
            out.append({k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in m.items()})
        return out
