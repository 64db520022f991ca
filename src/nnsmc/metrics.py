"""Scalar metrics of a run (the keys of ``metrics.json``).

All integrals are left Riemann sums over the recorded steps, which is exact
for the force (held constant over each step).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

METRIC_KEYS = (
    "y_err_final", "y_err_late_max", "theta_max", "settling_time_y",
    "iae_y", "iae_theta", "ise_y", "ise_theta", "effort", "u_max", "chattering",
    "diverged", "t_fail",
)
SETTLING_BAND = 0.02  # fraction of |yd|; 2 cm when yd = 0


def _f(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def compute(t: np.ndarray, x: np.ndarray, u: np.ndarray, yd: float, dt: float,
            diverged: bool = False, t_fail: float | None = None) -> dict[str, Any]:
    """Metrics of one trajectory.

    Parameters
    ----------
    t : (N,) array
        Sample times; row k holds the state at ``t[k]``.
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
    with np.errstate(over="ignore", invalid="ignore"):
        return _compute(t, x, u, yd, dt, diverged, t_fail)


def _compute(t, x, u, yd, dt, diverged, t_fail):
    n = len(t)
    ok = np.all(np.isfinite(x), axis=1) & np.isfinite(u)
    # Metrics are computed on the finite prefix; a diverged run's last row may be inf/NaN.
    last = int(np.argmin(ok)) if not ok.all() else n
    t, x, u = t[:last], x[:last], u[:last]
    if last == 0:
        return {k: (diverged if k == "diverged" else t_fail if k == "t_fail" else None) for k in METRIC_KEYS}
    ey = np.abs(x[:, 0] - yd)
    th = np.abs(x[:, 2])
    duration = float(t[-1] - t[0]) if last > 1 else dt
    applied = u[:-1] if last > 1 else u  # the last force is never held
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    band = SETTLING_BAND * abs(yd) if yd != 0 else SETTLING_BAND
    outside = np.nonzero(ey > band)[0]
    if outside.size == 0:
        settling: float | None = float(t[0])
    elif outside[-1] == last - 1:
        settling = None  # still outside the band at the end
    else:
        settling = float(t[outside[-1] + 1])
    return {
        "y_err_final": _f(ey[-1]),
        "y_err_late_max": _f(ey[half].max()),
        "theta_max": _f(th.max()),
        "settling_time_y": None if diverged else settling,
        "iae_y": _f(ey[:-1].sum() * dt) if last > 1 else 0.0,
        "iae_theta": _f(th[:-1].sum() * dt) if last > 1 else 0.0,
        "ise_y": _f((ey[:-1] ** 2).sum() * dt) if last > 1 else 0.0,
        "ise_theta": _f((th[:-1] ** 2).sum() * dt) if last > 1 else 0.0,
        "effort": _f((applied**2).sum() * dt) if last > 1 else 0.0,
        "u_max": _f(np.abs(applied).max()),
        "chattering": _f(np.abs(np.diff(applied)).sum() / duration) if applied.size > 1 else 0.0,
        "diverged": bool(diverged),
        "t_fail": t_fail,
    }
