"""Eq. 2-3 and eq. 14 batched across trials: per-trial constants and one compiled RK4 step.

:class:`BatchAnalyticPlant` steps every trial with :func:`nnsmc.kernels.rk4_step`,
which repeats the arithmetic of :func:`nnsmc.model.terms` and
:func:`nnsmc.model.rk4_step` operation by operation (same association order,
products of parameters precomputed only as the left-most factors that the
scalar code also multiplies first), so a trial stepped here follows the same
floating-point path as the same trial stepped by
:class:`nnsmc.plants.analytic.AnalyticPlant` (the tests check it bit for bit).

:class:`BatchScenario` holds the scenario's terms of eq. 14 per trial; a term
whose gain is zero in every trial of the batch is skipped (adding an exact
zero changes nothing for a finite state).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..model import CartPoleParams, PlantConstants
from ..scenarios import Scenario
from .. import kernels

Arr = np.ndarray


class BatchScenario:
    """The disturbance terms of eq. 14 for many trials: ``values`` (N, 6), columns :attr:`NAMES`."""

    NAMES = ("d1", "d2_amp", "d2_omega", "d2_phase", "fu1_gain", "fu2_gain")  # eq. 14 (pushes are refused)

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.active = any(s.accelerates for s in scenarios)
        self.values = np.array([[float(getattr(s, name)) for name in self.NAMES] for s in scenarios],
                               dtype=float).reshape(-1, len(self.NAMES))
        # a term is used if its gain is non-zero in some trial (decided once: compaction keeps it);
        # d1 is added whenever the scenario is active (a constant: nothing to skip)
        used = np.any(self.values != 0.0, axis=0) if len(self.values) else np.zeros(len(self.NAMES), bool)
        self.use_d2, self.use_fu1, self.use_fu2 = (bool(used[self.NAMES.index(n)])
                                                   for n in ("d2_amp", "fu1_gain", "fu2_gain"))

    def take(self, keep: Arr) -> None:
        self.values = self.values[keep]


def trig_of(th: Arr) -> tuple[Arr, Arr]:
    """``(sin th, cos th)``, computed once per step and shared by the law and the plant."""
    S, C = np.empty(len(th)), np.empty(len(th))
    kernels.sincos(th, S, C)
    return S, C


class BatchAnalyticPlant:
    """Eq. 14 with RK4 for many trials, each with its own true parameters and scenario.

    The plant protocol of :mod:`nnsmc.sweep.engine`: ``state()``, ``step(u, k)``,
    ``fault()`` (never: the analytic model has no resets) and ``take(keep)``.
    The state is one ``(4, N)`` array, stepped in place.
    """

    name = "analytic"

    def __init__(self, params: Sequence[CartPoleParams], scenarios: Sequence[Scenario], x0: Arr, dt: float) -> None:
        pc = PlantConstants.of(params)
        self.scen = BatchScenario(scenarios)
        n = len(params)
        P = np.empty((n, kernels.N_PLANT_COLS))
        P[:, kernels.ML], P[:, kernels.INERTIA], P[:, kernels.MM_INERTIA] = pc.ml, pc.inertia, pc.Mm_inertia
        P[:, kernels.MLMLG], P[:, kernels.MMMLG] = pc.mlmlg, pc.Mmmlg
        P[:, kernels.D1:kernels.FU2 + 1] = self.scen.values
        self.P = P
        self.dt = float(dt)
        self.X = np.ascontiguousarray(np.asarray(x0, dtype=float).reshape(-1, 4).T)
        self._kernel = kernels.rk4_step

    def state(self) -> tuple[Arr, Arr, Arr, Arr]:
        X = self.X
        return X[0], X[1], X[2], X[3]

    def step(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        """One RK4 step; ``trig`` = (sin, cos) of the current angles if already computed."""
        sc = self.scen
        S, C = trig if trig is not None else trig_of(self.X[2])
        self._kernel(self.P, self.X, u, k * self.dt, self.dt, sc.active, sc.use_fu1, sc.use_d2, sc.use_fu2, S, C)

    def step_begin(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        self.step(u, k, trig)

    def step_end(self) -> None:
        pass

    def fault(self) -> tuple[Arr, list[str]] | None:
        return None

    def take(self, keep: Arr) -> None:
        self.P = self.P[keep]
        self.scen.take(keep)
        self.X = np.ascontiguousarray(self.X[:, keep])

    def close(self) -> None:
        pass
