"""The analytic plant: eq. 14 integrated with fixed-step RK4 (or Euler)."""

from __future__ import annotations

import math

from ..errors import InputError
from ..model import CartPoleParams, State, euler_step, rk4_step
from ..scenarios import Scenario

INTEGRATORS = {"rk4": rk4_step, "euler": euler_step}


def _total_accel(p: CartPoleParams, scenario: Scenario):
    """The scenario's extra accelerations, pushes included (``M(q)^-1 Q``), or ``None``."""
    if not scenario.active:
        return None
    if not scenario.push_force:
        return scenario.accel
    lever = p.L
    mt, ml, inertia = p.M + p.m, p.m * p.lc, p.hinge_inertia

    def accel(t: float, y: float, yd: float, th: float, thd: float) -> tuple[float, float]:
        a_y, a_th = scenario.accel(t, y, yd, th, thd)
        qy, qth = scenario.push(t, th, lever)
        if qy or qth:
            off = ml * math.cos(th)
            det = mt * inertia - off * off
            a_y += (inertia * qy - off * qth) / det
            a_th += (mt * qth - off * qy) / det
        return a_y, a_th

    return accel


class AnalyticPlant:
    """Eq. 14 with the true parameters ``params`` and the scenario's disturbances.

    Parameters
    ----------
    params : CartPoleParams
        True plant parameters (mass error already applied).
    scenario : Scenario
        Disturbance terms; evaluated at every integrator stage.
    dt : float
        Time step [s].
    integrator : {"rk4", "euler"}
    """

    name = "analytic"

    def __init__(self, params: CartPoleParams, scenario: Scenario, dt: float, integrator: str = "rk4") -> None:
        if integrator not in INTEGRATORS:
            raise InputError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}")
        self.params = params
        self.scenario = scenario
        self.dt = float(dt)
        self._step = INTEGRATORS[integrator]
        self._accel = _total_accel(params, scenario)
        self._x: State = (0.0, 0.0, 0.0, 0.0)
        self._k = 0

    def reset(self, x0: State) -> None:
        self._x = tuple(float(v) for v in x0)  # type: ignore[assignment]
        self._k = 0

    def step(self, u: float) -> None:
        # Time from the step count, never accumulated (STYLE: drive by step count).
        try:
            self._x = self._step(self.params, self._x, u, self._k * self.dt, self.dt, self._accel)
        except (ValueError, OverflowError):
            # math.sin(inf) raises; an overflow inside a stage is a non-finite state, not a crash.
            self._x = (math.nan, math.nan, math.nan, math.nan)
        self._k += 1

    def state(self) -> State:
        return self._x

    def fault(self) -> str | None:
        return None

    def close(self) -> None:
        pass
