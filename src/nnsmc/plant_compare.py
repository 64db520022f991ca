"""The same closed loop on the analytic model and on the MuJoCo twin, and how far apart they are.

:func:`trajectory_differences` measures how far two trajectories are apart
(its largest ``|Δy|``, ``|Δθ|``, ``|Δu|`` are those :func:`nnsmc.crosscheck.compare_case`
reports), :func:`differences` adds the outcomes and the metrics: ``compare.json``.
Row ``k`` of one run is compared with row ``k`` of the other: both are the state at
``t_k = k dt``.  Only the rows both runs have, and where both are finite, are
compared; a run that stops earlier or ends in NaN shows in ``rows`` and
``same_outcome`` instead.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from .config import RunConfig
from .runner import RunResult, run

PLANTS = ("analytic", "mujoco")  # the order of every pair below: reference first
INTEGRATOR = "rk4"  # both plants' (nnsmc run's): the twin matches the model to round-off only with it
NOT_QUANTITIES = ("diverged", "reason")  # metrics.json keys that are an outcome, not a number


def run_both(configs: Mapping[str, RunConfig], integrator: str = INTEGRATOR) -> dict[str, RunResult]:
    """Run ``configs["analytic"]`` and ``configs["mujoco"]`` (the same run but for the plant)."""
    return {plant: run(configs[plant], integrator=integrator) for plant in PLANTS}


def outcome(result: RunResult) -> str:
    """``"completed"`` or ``"diverged"``: what ``nnsmc run``'s exit status says (0 or 1)."""
    return "diverged" if result.diverged else "completed"


def _max_abs(d: np.ndarray) -> float | None:
    ok = np.isfinite(d)
    return float(np.max(np.abs(d[ok]))) if ok.any() else None


def _rms(d: np.ndarray) -> float | None:
    ok = np.isfinite(d)
    return float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else None


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def metric_differences(analytic: Mapping[str, Any], mujoco: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Every numeric metric of either run: both values and ``mujoco - analytic`` (None unless both are numbers).

    Flags and texts (``diverged``, ``reason``) are left to :func:`differences`'s ``outcome``.
    """
    keys = list(analytic) + [k for k in mujoco if k not in analytic]
    out: dict[str, dict[str, Any]] = {}
    for k in keys:
        a, m = analytic.get(k), mujoco.get(k)
        if k in NOT_QUANTITIES or isinstance(a, (bool, str)) or isinstance(m, (bool, str)):
            continue  # a flag or a text
        out[k] = {"analytic": a, "mujoco": m,
                  "mujoco_minus_analytic": float(m - a) if _number(a) and _number(m) else None}
    return out


def trajectory_differences(analytic: np.ndarray, mujoco: np.ndarray) -> dict[str, Any]:
    """Row-by-row differences of two trajectories (rows ``t, y, y_dot, theta, theta_dot, u, ...``).

    Returns
    -------
    dict
        ``max_abs_dy`` [m], ``max_abs_dtheta`` [rad], ``rms_dtheta`` [rad] and ``max_abs_du`` [N]
        (the applied forces: rows ``0 .. n-2``) over the ``rows_compared`` rows that both
        have and where both states are finite (None where there are none), and ``rows``.
    """
    n = min(len(analytic), len(mujoco))
    a, m = analytic[:n, :6], mujoco[:n, :6]
    d = a - m
    with np.errstate(invalid="ignore"):
        both = np.isfinite(a[:, 1:5]).all(axis=1) & np.isfinite(m[:, 1:5]).all(axis=1)
    applied = both[: max(n - 1, 0)]
    return {
        "max_abs_dy": _max_abs(d[both, 1]),
        "max_abs_dtheta": _max_abs(d[both, 3]),
        "rms_dtheta": _rms(d[both, 3]),
        "max_abs_du": _max_abs(d[: max(n - 1, 0), 5][applied]) if n > 1 else 0.0,
        "rows_compared": int(both.sum()),
        "rows": {"analytic": len(analytic), "mujoco": len(mujoco)},
    }


def differences(analytic: RunResult, mujoco: RunResult) -> dict[str, Any]:
    """How far apart two runs of one closed loop are, row by row and metric by metric.

    Returns
    -------
    dict
        :func:`trajectory_differences`; ``outcome`` of each run (:func:`outcome`) and the
        ``reason`` of a diverged one; ``same_outcome``; ``metric_differences``
        (:func:`metric_differences`).
    """
    ends = {"analytic": outcome(analytic), "mujoco": outcome(mujoco)}
    return {
        **trajectory_differences(analytic.data, mujoco.data),
        "outcome": ends,
        "reason": {"analytic": analytic.reason, "mujoco": mujoco.reason},
        "same_outcome": ends["analytic"] == ends["mujoco"],
        "metric_differences": metric_differences(analytic.metrics, mujoco.metrics),
    }
