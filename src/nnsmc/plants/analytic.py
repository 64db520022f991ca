"""The analytic plant: eq. 14 integrated with fixed-step RK4, for one trial or many, by one compiled step.

:class:`BatchAnalyticPlant` steps every trial of a sweep with :func:`nnsmc.kernels.rk4_step`;
:class:`AnalyticPlant`, the plant of ``nnsmc run``, is the same class for one trial, so a
sweep trial and its single run step the same machine code (the tests compare them bit for
bit).  Each trial has its own true parameters and scenario: the disturbance terms of eq. 14
and a push, whose generalised force ``Q`` (:mod:`nnsmc.scenarios`) enters as
the accelerations ``M(q)^-1 Q``.  A term whose gain is zero in every trial is skipped
(adding an exact zero changes nothing for a finite state).  ``integrator = "euler"``
(the integrator comparison of ``nnsmc crosscheck`` only) steps :func:`nnsmc.systems.euler_step`.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .. import kernels, systems
from ..errors import InputError
from ..model import CartPoleParams, State
from ..scenarios import Scenario

Arr = np.ndarray
INTEGRATORS = ("rk4", "euler")


class BatchScenario:
    """The disturbance terms of eq. 14 and the pushes of many trials: ``values`` (N, 6), columns :attr:`NAMES`."""

    NAMES = ("d1", "d2_amp", "d2_omega", "d2_phase", "fu1_gain", "fu2_gain")  # eq. 14

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.active = any(s.accelerates for s in scenarios)
        self.pushed = any(s.push_force for s in scenarios)
        self.values = np.array([[float(getattr(s, name)) for name in self.NAMES] for s in scenarios],
                               dtype=float).reshape(-1, len(self.NAMES))
        # a term is used if its gain is non-zero in some trial (decided once: compaction keeps it);
        # d1 is added whenever the scenario is active (a constant: nothing to skip)
        used = np.any(self.values != 0.0, axis=0) if len(self.values) else np.zeros(len(self.NAMES), bool)
        self.use_d2, self.use_fu1, self.use_fu2 = (bool(used[self.NAMES.index(n)])
                                                   for n in ("d2_amp", "fu1_gain", "fu2_gain"))

    @property
    def flags(self) -> tuple[bool, bool, bool, bool, bool]:
        """``(active, use_fu1, use_d2, use_fu2, pushed)`` as :func:`nnsmc.kernels.rk4_step` takes them."""
        return self.active, self.use_fu1, self.use_d2, self.use_fu2, self.pushed


def trig_of(th: Arr) -> tuple[Arr, Arr]:
    """``(sin th, cos th)``, computed once per step and shared by the law and the plant."""
    S, C = np.empty(len(th)), np.empty(len(th))
    kernels.sincos(th, S, C)
    return S, C


def plant_matrix(params: Sequence[CartPoleParams], scenarios: Sequence[Scenario]) -> Arr:
    """The per-trial constants of :func:`nnsmc.kernels.rk4_step`, (N, ``kernels.N_PLANT_COLS``)."""
    K = kernels
    P = np.zeros((len(params), K.N_PLANT_COLS))
    P[:, K.D1:K.FU2 + 1] = BatchScenario(scenarios).values
    for i, (p, s) in enumerate(zip(params, scenarios)):
        system = systems.of(p)
        pc = system.constants(p)
        P[i, K.ML:K.MMMLG + 1], P[i, K.KIND] = pc[:K.PC_KIND], pc[K.PC_KIND]
        if s.push_force:
            if not system.pushes:
                raise InputError(f"the push fault is defined for a cart and a bob; the {system.name} has neither")
            P[i, K.MT], P[i, K.LEVER] = system.push_constants(p)
        P[i, K.PUSH_F], P[i, K.PUSH_T0], P[i, K.PUSH_T1] = s.push_force, s.push_time, s.push_time + s.push_duration
        P[i, K.PUSH_BOB] = float(s.push_at == "bob")
    return P


# run_one's MuJoCo arguments, unused by the analytic plant (the same types: one compiled loop)
NO_MUJOCO = (np.zeros(3, dtype=np.int64), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64),
             np.zeros((1, 5)), np.zeros((1, 1)), 0, 0, False, np.zeros(2, dtype=np.int32)[::2],
             np.zeros(4, dtype=np.int64))
# and its analytic ones, unused by MuJoCo
NO_ANALYTIC = (np.zeros((1, kernels.N_PLANT_COLS)), np.zeros((4, 1)), False, False, False, False, False)


def stretch_law(ctrl, acc, u: Arr, n: int, plant: str, *per_trial: Arr) -> tuple | None:
    """The compiled law's arguments (``ctrl.fast()``) for a compiled stretch of ``n`` trials, or
    ``None`` when there is none to run (no compiled law, no trial).

    The compiled loops index the per-trial arrays without bounds checks: an array of the force
    ``u``, of the accumulators ``acc``, of the law's state or of the plant's (``per_trial``) that is
    out of step with the trials is refused here instead of read past its end.
    """
    fast = ctrl.fast()
    if fast is None or n == 0:
        return None
    arrays = (u, acc.prev[0], acc.late_start, *per_trial)
    if len(u) != n or len(acc.late_start) != n or any(len(a) not in (0, n) for a in (*arrays, *fast[7]) if a.ndim):
        raise RuntimeError(f"batched {plant} plant: per-trial arrays out of step with its {n} trials")
    return fast


class BatchAnalyticPlant:
    """Eq. 14 with RK4 for many trials, each with its own true parameters and scenario.

    The plant protocol of :mod:`nnsmc.sweep.engine`: ``state()``, ``step(u, k)`` (also as
    ``step_begin`` / ``step_end``), ``fault()`` (never: the analytic model has no resets),
    ``take(keep)``, and ``fast_forward``, the compiled stretches of the engine's loop.
    The state is one ``(4, N)`` array, stepped in place.
    """

    name = "analytic"

    def __init__(self, params: Sequence[CartPoleParams], scenarios: Sequence[Scenario], x0: Arr, dt: float) -> None:
        self.scen = BatchScenario(scenarios)
        self.P = plant_matrix(params, scenarios)
        self.dt = float(dt)
        self.X = np.ascontiguousarray(np.asarray(x0, dtype=float).reshape(-1, 4).T)

    def state(self) -> tuple[Arr, Arr, Arr, Arr]:
        X = self.X
        return X[0], X[1], X[2], X[3]

    def step(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        """One RK4 step; ``trig`` = (sin, cos) of the current angles if already computed."""
        S, C = trig if trig is not None else trig_of(self.X[2])
        kernels.rk4_step(self.P, self.X, u, k * self.dt, self.dt, *self.scen.flags, S, C)

    def step_begin(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        self.step(u, k, trig)

    def step_end(self) -> None:
        pass

    def fast_forward(self, k: int, k_last: int, ctrl, acc, u: Arr, *, th_lim: float, rail: float,
                     control_every: int) -> tuple[int, int, Arr | None]:
        """Run whole steps ``k .. k_last - 1`` of the engine's loop in compiled code
        (:func:`nnsmc.kernels.run_batch`), as the MuJoCo batch does, until a step needs Python.

        Returns ``(k_next, how, u_pending)``: steps ``k .. k_next - 1`` are complete (metrics rows
        confirmed, ``u`` updated in place); ``u_pending`` is the law's output at ``k_next`` when it
        was not finite (the law's state has advanced: the loop must use it, not call the law again).
        """
        fast = stretch_law(ctrl, acc, u, self.X.shape[1], "analytic", self.P[:, 0])
        if fast is None or k_last <= k:
            return k, -1, None
        unew = np.empty(len(u))
        kind, LP, scv, pcv, V1, V2, M2, A = fast
        k1, how = kernels.run_batch(self.P, self.X, *self.scen.flags, k, k_last, control_every, self.dt, th_lim, rail,
                                    u, unew, kind, LP, scv, pcv, V1, V2, M2, A,
                                    acc.rows, acc.yd, acc.band, acc.prev, acc.s1, acc.s2, acc.u_max, acc.u_prev2,
                                    acc.tv, acc.theta_max, acc.late_max, acc.late_start, acc.last_out)
        acc.rows += k1 - k
        return k1, how, (unew if how == kernels.BAD_FORCE else None)

    def fault(self) -> tuple[Arr, list[str]] | None:
        return None

    def take(self, keep: Arr) -> None:
        self.P = self.P[keep]
        self.scen.values = self.scen.values[keep]
        self.X = np.ascontiguousarray(self.X[:, keep])

    def close(self) -> None:
        pass


class AnalyticPlant:
    """The plant of ``nnsmc run``: :class:`BatchAnalyticPlant` for one trial.

    Parameters
    ----------
    params : CartPoleParams
        True plant parameters (mass error already applied).
    scenario : Scenario
        Disturbance terms and push; evaluated at every integrator stage.
    dt : float
        Time step [s].
    integrator : {"rk4", "euler"}
    """

    name = "analytic"

    def __init__(self, params: CartPoleParams, scenario: Scenario, dt: float, integrator: str = "rk4") -> None:
        if integrator not in INTEGRATORS:
            raise InputError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}")
        if integrator == "euler" and scenario.push_force:
            raise InputError("the Euler integrator (for the integrator comparison) takes no push")
        self.params = params
        self.scenario = scenario
        self.dt = float(dt)
        self.integrator = integrator
        self._one = BatchAnalyticPlant([params], [scenario], np.zeros((1, 4)), dt)
        self._u = np.zeros(1)
        self._x: State = (0.0, 0.0, 0.0, 0.0)
        self._k = 0

    def reset(self, x0: State) -> None:
        self._x = tuple(float(v) for v in x0)  # type: ignore[assignment]
        self._one.X[:, 0] = self._x
        self._k = 0

    def step(self, u: float) -> None:
        # time from the step count, never accumulated (20 000 x 0.001 summed is not 20)
        if self.integrator == "euler":
            self._x = self._euler(u)
        else:
            self._u[0] = u
            self._one.step(self._u, self._k)
            self._x = tuple(self._one.X[:, 0].tolist())  # type: ignore[assignment]
        self._k += 1

    def _euler(self, u: float) -> State:
        sc = self.scenario
        accel = sc.accel if sc.accelerates else None
        try:
            return systems.euler_step(self.params, self._x, u, self._k * self.dt, self.dt, accel)
        except (ValueError, OverflowError):  # math.sin(inf) raises: a non-finite state, not a crash
            return (math.nan, math.nan, math.nan, math.nan)

    def state(self) -> State:
        return self._x

    @property
    def compiles(self) -> bool:
        """Whether :meth:`run_compiled` can step this plant (RK4; the Euler integrator is Python)."""
        return self.integrator == "rk4"

    def run_compiled(self, k0: int, k_last: int, law: tuple, u: Arr, sig: Arr, rec: Arr, *, th_lim: float,
                     rail: float, control_every: int) -> tuple[int, int] | None:
        """Steps ``k0 .. k_last`` of :func:`nnsmc.runner.simulate` in compiled code
        (:func:`nnsmc.kernels.run_one`), or ``None``: the Euler integrator steps in Python."""
        if not self.compiles:
            return None
        one = self._one
        k, how = kernels.run_one(False, *NO_MUJOCO, one.P, one.X, *one.scen.flags, k0, k_last, control_every,
                                 self.dt, th_lim, rail, u, sig, *law, rec)
        self._x = tuple(one.X[:, 0].tolist())  # type: ignore[assignment]
        self._k = min(k, k_last)  # the steps taken
        return k, how

    def fault(self) -> str | None:
        return None

    def close(self) -> None:
        pass
