"""Hierarchical sliding-mode controllers of eq. 4-13.

``u = ueq - eta · sw(S) / (alpha1 b1 + alpha2 b2)`` with the nominal model's
``f1, f2, b1, b2``; ``sw`` is ``sign`` (``smc``) or ``sat(S/phi)`` (``smc-sat``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import kernels, systems
from ..model import CartPoleParams
from ..params import Param
from ..surface import Surface
from .base import Controller
from .limits import U_MAX_PARAM, ForceLimit


# --- designs -------------------------------------------------------------------
# Values may be callables of the nominal plant: they are evaluated once the
# nominal parameters are resolved (so a model with another L gets its own design).
KAPPA = 1.5  # r = alpha2/alpha1 = KAPPA · L_eq; singular angle arccos(1/KAPPA) = 48.2 deg


def equivalent_length(p: CartPoleParams) -> float:
    """``L_eq = (J + m l²) / (m l)``: the point-mass pendulum with the same zero dynamics (L for the paper)."""
    return p.equivalent_length


def natural_rate(p: CartPoleParams) -> float:
    """``sqrt(g / L_eq)`` [1/s], the pendulum's time scale."""
    return math.sqrt(p.g / equivalent_length(p))


SMC_ETA = 2.0  # SMC's reaching gain (units of S per s); NNSMC's K is matched to it


def default_gain_at_upright(p: CartPoleParams) -> float:
    """``alpha1 b1 + alpha2 b2`` at upright for the default surface on the plant ``p``."""
    from ..model import terms

    _, _, b1, b2 = terms(p, 0.0, 0.0)
    return -1.0 * b1 - KAPPA * equivalent_length(p) * b2


SURFACE_PARAMS: dict[str, Param] = {
    "c1": Param(2.0, "chosen", "slope of s1 = c1 e1 + e2 [1/s]"),
    "c2": Param(4.0, "chosen", "slope of s2 = c2 e3 + e4 [1/s]"),
    "alpha1": Param(-1.0, "chosen", "weight of s1 in S"),
    "alpha2": Param(-0.45, "chosen", "weight of s2 in S"),
}

DEFAULT_SURFACE: dict[str, tuple[Any, str]] = {
    # docs/design.md: zero dynamics stable iff r = alpha2/alpha1 > L_eq and c2 > c1 > 0;
    # alpha1 < 0 makes alpha1 b1 + alpha2 b2 > 0 near upright (the paper's own condition, eq. 37).
    "alpha1": (-1.0, "chosen"),
    "alpha2": (lambda p: -KAPPA * equivalent_length(p), "chosen"),
    "c1": (lambda p: round(0.35 * natural_rate(p), 6), "chosen"),
    "c2": (lambda p: round(0.70 * natural_rate(p), 6), "chosen"),
}

PAPER_SURFACE: dict[str, tuple[Any, str]] = {
    # Section 5.2: alpha1 = 2/l², alpha2 = 1.  c1, c2 are not given: 1 and 1 (chosen);
    # the zero dynamics are unstable for every c1, c2 > 0 (docs/design.md).
    "alpha1": (lambda p: 2.0 / p.L**2, "paper"),
    "alpha2": (1.0, "paper"),
    "c1": (1.0, "chosen"),
    "c2": (1.0, "chosen"),
}


class HierarchicalSMC(Controller):
    """Hierarchical SMC, eq. 13, with ``sign(S)`` switching."""

    name = "smc"
    summary = "hierarchical sliding-mode control, eq. 4-13, sign(S)"
    switch = "sign"
    signal_names = ("S", "ueq", "usw")
    PARAMS = {
        **SURFACE_PARAMS,
        "eta": Param(SMC_ETA, "chosen", "reaching gain eta of eq. 10 [units of S per s]", check="positive"),
        "phi": Param(0.05, "chosen", "boundary-layer half-width of sat(S/phi) [units of S]", check="positive"),
        "u_max": U_MAX_PARAM,
    }
    DESIGNS = {
        "default": DEFAULT_SURFACE,
        "paper": PAPER_SURFACE,
    }

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        p = self.p
        self.surf = Surface.from_params(p)
        self.eta = float(p["eta"])
        self.phi = float(p["phi"])
        self.switch = p.get("switch", type(self).switch)
        self.limit = ForceLimit(p.get("u_max"))  # counts clipped steps (dm_control's ±10 N)
        # the compiled law's constants (nnsmc.kernels), shared with the batched sweep
        surf = self.surf
        self.sc = np.array([surf.c1, surf.c2, surf.alpha1, surf.alpha2, self.yd], dtype=float)
        self.pc = systems.of(self.nominal).constants(self.nominal)
        self.use_sign = self.switch == "sign"
        self.u_max = self.limit.bound

    def surface(self) -> dict[str, float]:
        s = self.surf
        return {"c1": s.c1, "c2": s.c2, "alpha1": s.alpha1, "alpha2": s.alpha2}

    def law_spec(self) -> tuple:
        return (kernels.LAW_SMC, kernels.law_params(kernels.LAW_SMC, neg_eta=-self.eta, phi=self.phi,
                                                    use_sign=self.use_sign, u_max=self.u_max), self.sc, self.pc)


class SaturatedSMC(HierarchicalSMC):
    """Hierarchical SMC with the boundary layer ``sat(S/phi)``."""

    name = "smc-sat"
    summary = "hierarchical sliding-mode control with sat(S/phi)"
    switch = "sat"
