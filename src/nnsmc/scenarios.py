"""Scenarios of section 6: what perturbs the true plant, as data.

The disturbances are accelerations added to the state equations (eq. 14)::

    ẍ2 += d1 + fu1_gain · x1 cos x1
    ẍ4 += d2_amp · sin(d2_omega t + d2_phase) + fu2_gain · x3 cos x2

``matched`` sets ``d1 = 0.2`` and ``d2 = 0.7 sin(π t / 12)``; ``unmatched``
adds ``Δfu1 = 0.22 x1 cos x1`` and ``Δfu2 = 1.2 x3 cos x2``.  Both plants call
:meth:`Scenario.accel` at every integrator stage, so they see the same thing.

A *push* is a horizontal force ``push_force`` [N] on the cart or on the bob
during ``[push_time, push_time + push_duration)``; it enters both plants as the
generalised force of :meth:`Scenario.push` (on the bob: ``(F, F l cos θ)``).
Mass error is not part of a scenario (see ``mass_scale``); sensor and actuator
faults are in :mod:`nnsmc.faults`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from .errors import InputError


@dataclass(frozen=True)
class Scenario:
    """Disturbance terms of eq. 14.  All zero is the unperturbed plant."""

    name: str = "none"
    d1: float = 0.0
    d2_amp: float = 0.0
    d2_omega: float = math.pi / 12.0
    d2_phase: float = 0.0
    fu1_gain: float = 0.0
    fu2_gain: float = 0.0
    push_force: float = 0.0
    push_time: float = 0.0
    push_duration: float = 0.05
    push_at: str = "cart"

    def __post_init__(self) -> None:
        if self.push_at not in ("cart", "bob"):
            raise InputError(f"push_at = {self.push_at!r} is not allowed: choose cart or bob")
        if self.push_duration <= 0:
            raise InputError(f"push_duration = {self.push_duration!r} is not allowed: it must be > 0")
        for f in fields(self):
            if f.name in ("name", "push_at"):
                continue
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise InputError(f"scenario parameter {f.name} = {v!r} is not allowed: it must be a finite number")

    @property
    def active(self) -> bool:
        """True when any disturbance term or a push is non-zero."""
        return any((self.d1, self.d2_amp, self.fu1_gain, self.fu2_gain, self.push_force))

    @property
    def accelerates(self) -> bool:
        """True when the acceleration terms of eq. 14 are non-zero."""
        return any((self.d1, self.d2_amp, self.fu1_gain, self.fu2_gain))

    def push(self, t: float, theta: float, lever: float) -> tuple[float, float]:
        """Generalised force ``(Q_y, Q_theta)`` of the push at time ``t``.

        ``lever`` is the hinge-to-bob distance; a horizontal force F at the bob
        does virtual work ``F d(y + lever sin θ)``, so ``Q = (F, F lever cos θ)``.
        """
        if not (self.push_time <= t < self.push_time + self.push_duration):
            return 0.0, 0.0
        f = self.push_force
        return (f, f * lever * math.cos(theta)) if self.push_at == "bob" else (f, 0.0)

    def accel(self, t: float, y: float, y_dot: float, theta: float, theta_dot: float) -> tuple[float, float]:
        """Extra accelerations ``(a_y, a_theta)`` on ẍ2 and ẍ4 at time ``t`` and state ``x``."""
        a_y = self.d1 + self.fu1_gain * y * math.cos(y)
        a_th = self.d2_amp * math.sin(self.d2_omega * t + self.d2_phase) + self.fu2_gain * theta * math.cos(y_dot)
        return a_y, a_th

    def with_values(self, **values: float) -> "Scenario":
        return replace(self, **values)


# Values from section 6 of the paper.
PRESETS: dict[str, dict[str, float]] = {
    "none": {},
    "matched": {"d1": 0.2, "d2_amp": 0.7, "d2_omega": math.pi / 12.0},
    "unmatched": {"d1": 0.2, "d2_amp": 0.7, "d2_omega": math.pi / 12.0, "fu1_gain": 0.22, "fu2_gain": 1.2},
}

PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Scenario) if f.name != "name")
NUMERIC_NAMES: tuple[str, ...] = tuple(n for n in PARAM_NAMES if n != "push_at")


def scenario(name: str, **overrides: float) -> Scenario:
    """The named scenario of section 6, with optional parameter overrides."""
    if name not in PRESETS:
        raise InputError(f"unknown scenario {name!r}; known: {', '.join(PRESETS)}")
    return Scenario(name=name, **{**PRESETS[name], **overrides})
