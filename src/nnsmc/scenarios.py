"""Scenarios of section 6: what perturbs the true plant, as data.

The disturbances are accelerations added to the state equations (eq. 14)::

    ẍ2 += d1 + fu1_gain · x1 cos x1
    ẍ4 += d2_amp · sin(d2_omega t + d2_phase) + fu2_gain · x3 cos x2

``matched`` sets ``d1 = 0.2`` and ``d2 = 0.7 sin(π t / 12)``; ``unmatched``
adds ``Δfu1 = 0.22 x1 cos x1`` and ``Δfu2 = 1.2 x3 cos x2``.  The terms are
computed once, by :func:`nnsmc.kernels.scenario_accel`, which both plants call at
every integrator stage (the analytic RK4, MuJoCo's disturbance callback), so they
see the same thing.

A *push* is a horizontal force ``push_force`` [N] on the cart or on the bob
during ``[push_time, push_time + push_duration)``; it enters both plants as the
generalised force ``(F, 0)`` on the cart, ``(F, F L cos θ)`` on the bob (a horizontal
force at the bob does virtual work ``F d(y + L sin θ)``), which :func:`nnsmc.kernels.rk4_step`
and MuJoCo's disturbance callback add.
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

    def accel(self, t: float, y: float, y_dot: float, theta: float, theta_dot: float) -> tuple[float, float]:
        """Extra accelerations ``(a_y, a_theta)`` on ẍ2 and ẍ4 at time ``t`` and state ``x``.

        The compiled :func:`nnsmc.kernels.scenario_accel`, the terms both plants add at every stage.
        """
        from . import kernels

        return kernels.scenario_accel(self.d1, self.d2_amp, self.d2_omega, self.d2_phase, self.fu1_gain,
                                      self.fu2_gain, float(t), float(y), float(y_dot), float(theta),
                                      self.fu1_gain != 0.0, self.d2_amp != 0.0, self.fu2_gain != 0.0)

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
