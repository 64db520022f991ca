"""Sensor and actuator faults: what the controller measures and what the plant gets.

* sensor noise: ``x_meas = x + sigma * N(0, 1)`` per state, drawn from the run's
  seeded :class:`numpy.random.Generator` (``noise_y``, ``noise_ydot``,
  ``noise_theta``, ``noise_thetadot``: standard deviations);
* measurement delay: the controller sees the state of ``delay`` seconds ago
  (an integer number of steps; the initial state before that);
* actuator faults from ``fault_time`` on: the force is multiplied by ``gain``
  (a gain loss is ``gain < 1``) and clipped to ``±force_limit``.

The push on the cart or the bob is a disturbance of the plant, in
:mod:`nnsmc.scenarios`.  With every fault at its default the runner takes the
same path as without this module, and the results are identical.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from .errors import InputError
from .model import State


@dataclass(frozen=True)
class Faults:
    noise_y: float = 0.0
    noise_ydot: float = 0.0
    noise_theta: float = 0.0
    noise_thetadot: float = 0.0
    delay: float = 0.0
    gain: float = 1.0
    force_limit: float | None = None
    fault_time: float = 0.0

    def __post_init__(self) -> None:
        for name in ("noise_y", "noise_ydot", "noise_theta", "noise_thetadot", "delay", "fault_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} = {v!r} is not allowed: it must be a finite number >= 0")
        if not math.isfinite(self.gain):
            raise InputError(f"gain = {self.gain!r} is not allowed: it must be finite")
        if self.force_limit is not None and not (math.isfinite(self.force_limit) and self.force_limit > 0):
            raise InputError(f"force_limit = {self.force_limit!r} is not allowed: it must be a finite number > 0")

    @property
    def noisy(self) -> bool:
        return any((self.noise_y, self.noise_ydot, self.noise_theta, self.noise_thetadot))

    @property
    def sensing(self) -> bool:
        return self.noisy or self.delay > 0

    @property
    def actuating(self) -> bool:
        return self.gain != 1.0 or self.force_limit is not None


FAULT_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Faults))


class Sensor:
    """Delayed, noisy measurement of the true state."""

    def __init__(self, faults: Faults, dt: float, x0: State, rng: np.random.Generator) -> None:
        steps = faults.delay / dt
        self.delay_steps = int(round(steps))
        if abs(self.delay_steps - steps) > 1e-9 * max(1.0, steps):
            raise InputError(f"delay = {faults.delay!r} is not an integer multiple of dt = {dt!r}")
        self.sigma = np.array([faults.noise_y, faults.noise_ydot, faults.noise_theta, faults.noise_thetadot])
        self.noisy = faults.noisy
        self.rng = rng
        self.history: deque[State] = deque([tuple(x0)] * (self.delay_steps + 1), maxlen=self.delay_steps + 1)

    def __call__(self, x: State) -> State:
        """Measurement at the current step, given the true state ``x`` of this step."""
        self.history.append(x)
        seen = self.history[0]
        if not self.noisy:
            return seen
        noise = self.sigma * self.rng.standard_normal(4)
        return (seen[0] + noise[0], seen[1] + noise[1], seen[2] + noise[2], seen[3] + noise[3])


class Actuator:
    """Gain loss and force limit from ``fault_time`` on."""

    def __init__(self, faults: Faults) -> None:
        self.t0 = faults.fault_time
        self.gain = faults.gain
        self.limit = faults.force_limit if faults.force_limit is not None else math.inf

    def __call__(self, t: float, u: float) -> float:
        if t < self.t0:
            return u
        u = self.gain * u
        return -self.limit if u < -self.limit else self.limit if u > self.limit else u
