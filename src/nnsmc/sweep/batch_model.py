"""Eq. 2-3 and eq. 14 vectorised across trials: one numpy array per quantity.

:func:`terms` and :func:`rk4_step` repeat the arithmetic of
:func:`nnsmc.model.terms` and :func:`nnsmc.model.rk4_step` operation by
operation (same association order, products of parameters precomputed only
as the left-most factors that the scalar code also multiplies first), so a
trial stepped here follows the same floating-point path as the same trial
stepped by :class:`nnsmc.plants.analytic.AnalyticPlant`.  numpy's ``sin`` and
``cos`` agree with :mod:`math` on this machine (checked by the tests); the
known difference from a scalar run is elsewhere (docs/sweeps.md).

:class:`BatchScenario` evaluates the scenario's accelerations
(:meth:`nnsmc.scenarios.Scenario.accel`) at every RK4 stage, per trial.
A term whose gain is zero in every trial of the batch is skipped (adding an
exact zero changes nothing for a finite state); a time term with the same
frequency and phase in every trial is one :func:`math.sin` per stage.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from ..model import CartPoleParams
from ..scenarios import Scenario

Arr = np.ndarray


class PlantConstants:
    """The products of parameters that :func:`terms` needs, for scalars or per-trial arrays.

    Parameters
    ----------
    M, m, lc, J, g : float or ndarray
        Cart mass, pendulum mass, hinge to centre of mass, inertia about the
        centre of mass, gravity.
    """

    __slots__ = ("M", "m", "lc", "J", "g", "ml", "inertia", "Mm_inertia", "mlmlg", "Mmmlg")

    def __init__(self, M: Any, m: Any, lc: Any, J: Any, g: Any) -> None:
        self.M, self.m, self.lc, self.J, self.g = M, m, lc, J, g
        self.ml = m * lc
        self.inertia = J + self.ml * lc
        self.Mm_inertia = (M + m) * self.inertia  # (p.M + p.m) * inertia
        self.mlmlg = self.ml * self.ml * g  # ml * ml * p.g (then * s * c)
        self.Mmmlg = (M + m) * self.ml * g  # (p.M + p.m) * ml * p.g (then * s)

    @classmethod
    def of(cls, params: Sequence[CartPoleParams] | CartPoleParams) -> "PlantConstants":
        """Constants of one plant (Python floats) or of one plant per trial (arrays)."""
        if isinstance(params, CartPoleParams):
            return cls(params.M, params.m, params.lc, params.J, params.g)
        arr = lambda name: np.array([getattr(p, name) for p in params], dtype=float)  # noqa: E731
        return cls(arr("M"), arr("m"), arr("lc"), arr("J"), arr("g"))

    def take(self, keep: Arr) -> "PlantConstants":
        """The constants of the trials ``keep`` (indices or mask)."""
        out = object.__new__(PlantConstants)
        for name in self.__slots__:
            v = getattr(self, name)
            setattr(out, name, v[keep] if isinstance(v, np.ndarray) else v)
        return out


def terms(p: PlantConstants, theta: Arr, theta_dot: Arr, trig: tuple[Arr, Arr] | None = None
          ) -> tuple[Arr, Arr, Arr, Arr]:
    """``(f1, f2, b1, -b2)`` of eq. 2-3, elementwise (the arithmetic of :func:`nnsmc.model.terms`).

    The last value is ``q = -b2 = (ml cos θ) / det``: ``b2 = (-ml) c / det`` is
    exactly ``-q`` (negation is exact and division symmetric), so callers write
    ``f2 - q u`` for ``f2 + b2 u`` and ``a1 b1 - a2 q`` for ``a1 b1 + a2 b2``, the
    same floating-point results without the negation.  ``trig`` is
    ``(sin θ, cos θ)`` if already computed.
    """
    s, c = (np.sin(theta), np.cos(theta)) if trig is None else trig
    ml = p.ml
    mlc = ml * c
    det = p.Mm_inertia - mlc * mlc  # (ml * c) ** 2 is x * x
    cent = ml * theta_dot * theta_dot * s
    f1 = (p.inertia * cent - p.mlmlg * s * c) / det
    f2 = (p.Mmmlg * s - mlc * cent) / det
    b1 = p.inertia / det
    return f1, f2, b1, mlc / det


class BatchScenario:
    """The disturbance terms of eq. 14 for many trials (scalars where every trial agrees)."""

    NAMES = ("d1", "d2_amp", "d2_omega", "d2_phase", "fu1_gain", "fu2_gain")  # eq. 14 (pushes are refused)

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.active = any(s.accelerates for s in scenarios)
        for name in self.NAMES:
            vals = np.array([getattr(s, name) for s in scenarios], dtype=float)
            same = vals.size == 0 or bool(np.all(vals == vals[0]))
            setattr(self, name, float(vals[0]) if same and vals.size else vals)
        self._zero = {name: self._all_zero(getattr(self, name)) for name in ("d1", "d2_amp", "fu1_gain", "fu2_gain")}

    @staticmethod
    def _all_zero(v: Any) -> bool:
        return bool(np.all(np.asarray(v) == 0.0))

    def take(self, keep: Arr) -> None:
        for name in self.NAMES:
            v = getattr(self, name)
            if isinstance(v, np.ndarray):
                setattr(self, name, v[keep])

    def accel(self, t: Any, y: Arr | None, y_dot: Arr, theta: Arr, with_d1: bool = True,
              d2: Any = None) -> tuple[Any, Any]:
        """``(a_y, a_theta)`` as :meth:`Scenario.accel` (``theta_dot`` does not enter it);
        ``with_d1 = False`` leaves out the constant ``d1`` (the MuJoCo batch applies it as gravity);
        ``d2`` is the time term ``d2_amp sin(d2_omega t + d2_phase)`` if already known."""
        z = self._zero
        d1 = self.d1 if with_d1 else 0.0
        a_y: Any = d1
        if not z["fu1_gain"]:
            a_y = d1 + self.fu1_gain * y * np.cos(y)
        a_th: Any = 0.0
        if not z["d2_amp"]:
            a_th = self.d2_term(t) if d2 is None else d2
        if not z["fu2_gain"]:
            a_th = a_th + self.fu2_gain * theta * np.cos(y_dot)
        return a_y, a_th

    def d2_term(self, t: Any) -> Any:
        arg = self.d2_omega * t + self.d2_phase
        return self.d2_amp * (math.sin(arg) if isinstance(arg, float) else np.sin(arg))

    @property
    def uses_y(self) -> bool:
        return not self._zero["fu1_gain"]


def _deriv(p: PlantConstants, x2: Arr, x3: Arr, u: Arr, acc: tuple[Any, Any] | None, trig=None):
    f1, f2, b1, q = terms(p, x2, x3, trig)
    if acc is None:
        return f1 + b1 * u, f2 - q * u
    return f1 + b1 * u + acc[0], f2 - q * u + acc[1]


def rk4_step(p: PlantConstants, scen: BatchScenario | None, x: tuple[Arr, Arr, Arr, Arr], u: Arr, t: float,
             dt: float, trig: tuple[Arr, Arr] | None = None) -> tuple[Arr, Arr, Arr, Arr]:
    """One classical RK4 step of eq. 14 for every trial, ``u`` held (zero-order hold).

    ``x = (y, y_dot, theta, theta_dot)``; the scenario's accelerations are
    evaluated at each stage (times ``t, t+dt/2, t+dt/2, t+dt``); ``trig`` is
    ``(sin θ, cos θ)`` at ``x`` if the caller has it.  The stage positions ``y``
    are computed only if the scenario uses them (``Δfu1``): they enter nothing else.
    """
    y, v, th, w = x
    h2 = 0.5 * dt
    active = scen is not None and scen.active
    uses_y = active and scen.uses_y  # type: ignore[union-attr]
    d2 = None
    if active and not scen._zero["d2_amp"]:  # type: ignore[union-attr]
        d2 = scen.d2_term(t + h2)  # stages 2 and 3 share their time  # type: ignore[union-attr]

    def acc(ts: float, ys: Arr | None, vs: Arr, ths: Arr, d2s: Any = None):
        return scen.accel(ts, ys, vs, ths, d2=d2s) if active else None  # type: ignore[union-attr]

    a1, b1_ = _deriv(p, th, w, u, acc(t, y, v, th), trig)  # k1 = (v, a1, w, b1_)
    v2, th2, w2 = v + h2 * a1, th + h2 * w, w + h2 * b1_
    y2 = y + h2 * v if uses_y else None
    a2, b2_ = _deriv(p, th2, w2, u, acc(t + h2, y2, v2, th2, d2))
    v3, th3, w3 = v + h2 * a2, th + h2 * w2, w + h2 * b2_
    y3 = y + h2 * v2 if uses_y else None
    a3, b3_ = _deriv(p, th3, w3, u, acc(t + h2, y3, v3, th3, d2))
    v4, th4, w4 = v + dt * a3, th + dt * w3, w + dt * b3_
    y4 = y + dt * v3 if uses_y else None
    a4, b4_ = _deriv(p, th4, w4, u, acc(t + dt, y4, v4, th4))
    k = dt / 6.0
    return (
        y + k * (v + 2.0 * v2 + 2.0 * v3 + v4),
        v + k * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        th + k * (w + 2.0 * w2 + 2.0 * w3 + w4),
        w + k * (b1_ + 2.0 * b2_ + 2.0 * b3_ + b4_),
    )


class BatchAnalyticPlant:
    """Eq. 14 with RK4 for many trials, each with its own true parameters and scenario.

    The plant protocol of :mod:`nnsmc.sweep.engine`: ``state()``, ``step(u, k)``,
    ``fault()`` (never: the analytic model has no resets) and ``take(keep)``.
    """

    name = "analytic"

    def __init__(self, params: Sequence[CartPoleParams], scenarios: Sequence[Scenario], x0: Arr, dt: float) -> None:
        self.p = PlantConstants.of(params)
        self.scen = BatchScenario(scenarios)
        self.dt = float(dt)
        x0 = np.asarray(x0, dtype=float).reshape(-1, 4)
        self.x = tuple(x0[:, i].copy() for i in range(4))

    def state(self) -> tuple[Arr, Arr, Arr, Arr]:
        return self.x  # type: ignore[return-value]

    def step(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        self.x = rk4_step(self.p, self.scen, self.x, u, k * self.dt, self.dt, trig)  # type: ignore[arg-type]

    def step_begin(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        self.step(u, k, trig)

    def step_end(self) -> None:
        pass

    def fault(self) -> tuple[Arr, list[str]] | None:
        return None

    def take(self, keep: Arr) -> None:
        self.p = self.p.take(keep)
        self.scen.take(keep)
        self.x = tuple(v[keep] for v in self.x)

    def close(self) -> None:
        pass
