"""Parameter-randomised Monte Carlo sweeps (issue 5): spec, batched stepping, executors, results.

* :mod:`.spec` and :mod:`.distributions`: the sweep as data (TOML) and its seeding;
* :mod:`.batch_controllers`, :mod:`.mujoco_batch`: many trials per worker in one
  batched loop (the analytic plant of :mod:`nnsmc.plants.analytic`, and MuJoCo's ``mj_step``
  called from compiled code), whose per-step work is the compiled kernels of :mod:`nnsmc.kernels`;
* :mod:`.engine`: the runner's rules, the metrics streamed (:class:`nnsmc.metrics.Accumulators`);
* :mod:`.store` and :mod:`.executors`: resumable results, local processes or a Dask cluster;
* :mod:`.report` and :mod:`.robustness`: ``nnsmc sweep-report`` and the reproduction's section.

docs/sweeps.md describes the format, the seeding, the resume rules and the tolerances.
"""

from __future__ import annotations

from .spec import SweepSpec, Trial, build_spec, load_spec

__all__ = ["SweepSpec", "Trial", "build_spec", "load_spec"]
