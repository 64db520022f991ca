"""One run of a sweep, alone: the batched engine and the single-run code side by side.

``nnsmc sweep --spec DIR/spec.toml --controller C --index I --out REPLAY`` runs
trial ``I`` of controller ``C``

* with the batched engine (a batch of one): its metrics are the row the sweep
  wrote, bit for bit (a trial's arithmetic does not depend on the batch's length
  or on its position in it; the tests check it);
* with the code of ``nnsmc run`` (:func:`nnsmc.runner.simulate` on
  :class:`AnalyticPlant` or :class:`MujocoPlant` built from the trial's true
  plant), writing its ``trajectory.csv``, ``metrics.json`` and ``config.json``.

The two metric sets are the same bits: both run the same plant step, law and metric
accumulators (docs/sweeps.md §7; the tests compare them with ``==``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .. import outputs
from ..metrics import METRIC_KEYS
from ..versions import versions
from .engine import run_trials, single_trial, success_of
from .spec import SweepSpec, Trial


def batched_run(spec: SweepSpec, controller: str, trial: Trial) -> dict[str, Any]:
    """The trial's metrics from the batched engine (a batch of one)."""
    m = run_trials(spec, controller, [trial])[0]
    return {k: m[k] for k in (*METRIC_KEYS, "reason")}


def max_relative_difference(a: dict[str, Any], b: dict[str, Any]) -> float:
    """Largest ``|a - b| / max(|a|, |b|)`` over the numeric metrics (inf if a flag or a None differs)."""
    worst = 0.0
    for k in METRIC_KEYS:
        x, y = a[k], b[k]
        if isinstance(x, bool) or isinstance(y, bool) or x is None or y is None:
            if x != y:
                return math.inf
            continue
        scale = max(abs(x), abs(y))
        if scale > 0:
            worst = max(worst, abs(x - y) / scale)
    return worst


def replay(spec: SweepSpec, controller: str, index: int, out: str | Path | None = None,
           overwrite: bool = False) -> dict[str, Any]:
    """Run trial ``index`` of ``controller`` both ways; write the single run's files to ``out``."""
    trial = spec.trial(index)
    batch = batched_run(spec, controller, trial)
    single = single_trial(spec, controller, trial)
    cfg = spec.configs[controller]
    ok, why = success_of(batch, spec.success)
    info = {
        "controller": controller, "plant": spec.plant, "index": index, "seed": trial.seed,
        "sampled": trial.sampled, "batched": batch, "single": single.metrics, "success": ok, "failure": why,
        "max_relative_difference": max_relative_difference(batch, single.metrics),
    }
    if out is not None:
        out = outputs.prepare_dir(out, overwrite=overwrite)
        outputs.write_trajectory(out / "trajectory.csv", single.columns, single.data)
        outputs.write_json(out / "metrics.json", single.metrics)
        outputs.write_json(out / "batch_metrics.json", batch)
        outputs.write_json(out / "config.json", {
            "note": "trial of a sweep: the true plant, scenario and start below are the trial's; the controller "
                    "knows only its nominal plant (controller_config)",
            "sweep": spec.canonical(), "sweep_digest": spec.digest(), "controller": controller, "index": index,
            "seed": trial.seed, "sampled": trial.sampled, "true_plant": trial.params.as_dict(),
            "scenario": {k: getattr(trial.scenario, k) for k in ("name", "d1", "d2_amp", "d2_omega", "d2_phase",
                                                                 "fu1_gain", "fu2_gain")},
            "x0": list(trial.x0), "controller_config": cfg.as_json(), "versions": versions()})
        info["out"] = str(out)
    return info
