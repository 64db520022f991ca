"""An optional force limit shared by the controllers that accept ``u_max``.

A real actuator saturates (dm_control's cartpole: ``|ctrl| <= 1`` with gear 10,
so ``|u| <= 10 N``).  A controller that knows the limit clips its own output,
so that what it believes it applied is what the plant received (the STSMC's
integrator uses this for anti-windup), and counts how often it clipped.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..params import Param

U_MAX_PARAM = Param(None, "chosen", "force limit [N]: the law's output is clipped to [-u_max, u_max] and clipped "
                    "steps are counted; none = unlimited (the paper's plant has no limit)",
                    check="positive", optional=True)


class ForceLimit:
    """Clip a force to ``[-u_max, u_max]`` and count the clipped steps.

    Parameters
    ----------
    u_max : float or None
        Force limit [N]; ``None`` passes every force through.
    """

    def __init__(self, u_max: float | None) -> None:
        self.u_max = None if u_max is None else float(u_max)
        self.steps = 0
        self.clipped = 0

    def reset(self) -> None:
        """Forget the counts."""
        self.steps = 0
        self.clipped = 0

    def __call__(self, u: float) -> float:
        """``u`` clipped to the limit."""
        self.steps += 1
        lim = self.u_max
        if lim is None or not abs(u) > lim:  # NaN passes through: the runner reports it
            return u
        self.clipped += 1
        return lim if u > lim else -lim

    @property
    def bound(self) -> float:
        """The limit as the compiled laws take it: ``inf`` for none (the clip then changes nothing)."""
        return math.inf if self.u_max is None else self.u_max

    def note(self, u: float) -> float:
        """Count a force the compiled law has already clipped (``|u| = u_max``); returns it.

        A force the law gave exactly at the limit counts as clipped too (it cannot be told apart).
        """
        self.steps += 1
        if self.u_max is not None and abs(u) == self.u_max:
            self.clipped += 1
        return u

    def note_all(self, u: Any) -> None:
        """:meth:`note` of each force of the array ``u`` (a compiled stretch's calls)."""
        self.steps += len(u)
        if self.u_max is not None:
            self.clipped += int(np.count_nonzero(np.abs(u) == self.u_max))

    @property
    def fraction(self) -> float:
        """Fraction of the calls since the last reset that were clipped."""
        return self.clipped / self.steps if self.steps else 0.0
