"""Scalar metrics of a run (the keys of ``metrics.json``), one definition for single runs and sweeps.

All integrals are left Riemann sums over the recorded steps, which is exact
for the force (held constant over each step).  The metrics are accumulated row
by row by the compiled :func:`nnsmc.kernels.confirm` (a sweep: every trial at each
step) and :func:`nnsmc.kernels.confirm_rows` (a single run: its whole trajectory),
which share one per-row body, so a sweep trial's metrics and its single run's are
the same bits whenever their trajectories are.  On the finite prefix of a run:

* rows ``0 .. last-1`` are the finite rows; sums over ``|y - yd|``, ``|theta|``
  and the applied forces take a row's values when the *next* row is confirmed
  finite (the last row's force is never applied);
* ``y_err_late_max`` is the maximum over the rows with
  ``t >= t[0] + (t[last-1] - t[0]) / 2`` (:func:`late_start_row`).  A sweep needs
  that row before the run ends: the engine gives each trial its ``late_start``,
  exact for the runs that complete, and runs the trials that stopped early a
  second time with theirs (:mod:`nnsmc.sweep.engine`);
* ``settling_time_y`` from the last row outside the band.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import kernels
from .resources import row_chunks

METRIC_KEYS = (
    "y_err_final", "y_err_late_max", "theta_max", "settling_time_y",
    "iae_y", "iae_theta", "ise_y", "ise_theta", "effort", "u_max", "chattering",
    "diverged", "t_fail",
)
SETTLING_BAND = 0.02  # fraction of |yd|; 2 cm when yd = 0

Arr = np.ndarray


CART_POLE_COORDS = (("y", "m"), ("theta", "rad"))  # the actuated and passive coordinate's name and unit


def passive_limit_reason(value: float, limit: float, coords=CART_POLE_COORDS) -> str:
    """Why a run stopped at the passive coordinate's limit (``coords``: x1's and x3's name and unit)."""
    name, unit = coords[1]
    return f"|{name}| = {abs(value):.4g} {unit} exceeds theta_limit = {limit:.4g} {unit}"


def rail_reason(value: float, limit: float, coords=CART_POLE_COORDS) -> str:
    """Why a run stopped at the end of the rail."""
    name, unit = coords[0]
    return f"the cart left the rail: |{name}| = {abs(value):.4g} {unit} > rail = {limit:.4g} {unit}"


def late_start_row(last: int, dt: float) -> int:
    """First row of the second half of a run with ``last`` finite rows: the first ``k`` with
    ``k dt >= t[0] + (t[last-1] - t[0]) / 2`` in the float arithmetic of ``t = arange(last) * dt``
    (without building ``t``: ``k dt`` grows with ``k``, so the row is next to ``(last - 1) / 2``)."""
    if last <= 0:
        return 0
    half = 0.0 + 0.5 * (float(last - 1) * dt - 0.0)
    k = max(0, (last - 1) // 2 - 2)
    while k > 0 and float(k) * dt >= half:  # not reached for any finite dt > 0 (kept for dt's round-off)
        k -= 1
    while float(k) * dt < half:
        k += 1
    return k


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

    def _state(self) -> tuple:
        return (self.prev, self.s1, self.s2, self.u_max, self.u_prev2, self.tv, self.theta_max, self.late_max,
                self.late_start, self.last_out)

    def take(self, keep: Arr) -> None:
        for name in self.ARRAYS:
            setattr(self, name, getattr(self, name)[keep])
        for name in self.STACKED:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:, keep]))

    def confirm(self, y: Arr, th: Arr, u: Arr) -> None:
        """Row ``self.rows`` is finite (state and force) for every active trial (one compiled pass)."""
        kernels.confirm(self.rows, y, th, u, self.yd, self.band, *self._state())
        self.rows += 1

    def confirm_rows(self, y: Arr, th: Arr, u: Arr) -> None:
        """The next ``len(y)`` rows of a one-trial accumulator's trajectory (all finite), in one compiled pass."""
        kernels.confirm_rows(self.rows, np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(th, dtype=float),
                             np.ascontiguousarray(u, dtype=float), self.yd, self.band, *self._state())
        self.rows += len(y)

    def finish(self, sel: Arr, dt: float, diverged: bool) -> list[dict[str, Any]]:
        """Metric dicts (keys of :data:`METRIC_KEYS` but ``diverged``, ``t_fail``)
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
                duration = (last - 1) * dt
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
            out.append({k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in m.items()})
        return out


def compute(t: np.ndarray, x: np.ndarray, u: np.ndarray, yd: float, dt: float,
            diverged: bool = False, t_fail: float | None = None) -> dict[str, Any]:
    """Metrics of one trajectory, with the accumulators a sweep uses.

    Parameters
    ----------
    t : (N,) array
        Sample times; row k holds the state at ``t[k] = k dt`` (the accumulators count rows, so
        only the rows matter: the times are those of the runner, k dt).
    x : (N, 4) array
        States.
    u : (N,) array
        Force held from ``t[k]`` to ``t[k+1]`` (the last one is never applied).
    yd : float
        Target position.
    dt : float
        Time step.
    diverged, t_fail
        Failure flag and time from the runner.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 4)
    u = np.asarray(u, dtype=float)
    # the metrics cover the finite prefix; a diverged run's last row may be inf/NaN.  Two passes a
    # chunk at a time: a long (spooled) trajectory is never copied whole.
    last = len(u)
    for first, end in row_chunks(len(u)):
        with np.errstate(invalid="ignore"):
            ok = np.all(np.isfinite(x[first:end]), axis=1) & np.isfinite(u[first:end])
        if not ok.all():
            last = first + int(np.argmin(ok))
            break
    acc = Accumulators(np.array([late_start_row(last, dt)]), yd)
    for first, end in row_chunks(last):
        acc.confirm_rows(x[first:end, 0], x[first:end, 2], u[first:end])
    m = acc.finish(np.zeros(1, dtype=np.int64), dt, diverged)[0]
    return {**m, "diverged": bool(diverged), "t_fail": t_fail}
