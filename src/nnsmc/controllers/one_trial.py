"""The arrays through which a scalar controller calls its compiled law for a batch of one.

Every built-in law is written once, in :mod:`nnsmc.kernels`, as a loop over trials; a
sweep calls it for many trials and ``nnsmc run``'s controller for one.  This holds the
one-element inputs, the output and the signal row of that call, allocated once.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import State


class OneTrial:
    """``y, v, th, w`` (the state), ``S, C`` (sin and cos of ``th``), ``out`` and ``sig`` (1, n_signals)."""

    __slots__ = ("y", "v", "th", "w", "S", "C", "out", "sig")

    def __init__(self, n_signals: int) -> None:
        self.y, self.v, self.th, self.w = (np.zeros(1) for _ in range(4))
        self.S, self.C = np.zeros(1), np.zeros(1)
        self.out = np.zeros(1)
        self.sig = np.zeros((1, n_signals))

    def load(self, x: State) -> None:
        """Write the measured state (and sin, cos of its angle: libm's, as the kernels' ``sincos``)."""
        self.y[0], self.v[0], self.th[0], self.w[0] = x
        th = self.th[0]
        self.S[0] = math.sin(th)
        self.C[0] = math.cos(th)

    def signals(self) -> tuple[float, ...]:
        return tuple(self.sig[0].tolist())
