"""Super-twisting (second-order) sliding-mode control on the hierarchical surface (beyond the paper).

Same surface ``S = alpha1 (c1 e1 + e2) + alpha2 (c2 e3 + e4)`` and nominal
equivalent control as ``smc`` (eq. 4-8, :class:`nnsmc.surface.Surface`, the
``default`` and ``paper`` designs of :mod:`nnsmc.controllers.smc`), with the
switching term replaced by the super-twisting algorithm (Levant 1993):

    u  = ueq + v / g_S,          g_S = alpha1 b1 + alpha2 b2   (nominal)
    v  = -k1 |S|^(1/2) sign(S) + w
    dw/dt = -k2 sign(S)          (explicit Euler at the control period)

so that on the true plant ``dS/dt = gamma v + rho(t, x)``: ``gamma = g_S,true /
g_S,nominal`` (0.83 and 1.25 for the 20 % mass errors) and ``rho`` lumps the
remaining model error and the disturbances, in units of S per second.  ``v``
is continuous (the discontinuity is integrated into ``w``), so the force does
not chatter.  For ``gamma = 1`` and ``|d rho/dt| <= C`` the gains

    k1 = 1.5 sqrt(C),   k2 = 1.1 C

are Levant's recommended setting (Levant 1998, for the robust differentiator,
which is the same algorithm).  It does *not* satisfy the classical sufficient
conditions, which are conservative (Levant's own ``k2 > C``,
``k1² >= 4 C (k2 + C)/(k2 - C)`` would need ``k1 >= 9.2 sqrt(C)`` with
``k2 = 1.1 C``; Moreno & Osorio's quadratic Lyapunov function also asks for a
larger ``k1``); its convergence was proved later by Seeber & Horn (2017).  (The
references are as we recall them; they were not re-read for this code.)
``C`` is a parameter; ``k1`` and ``k2`` follow from it unless set.  How ``C``
was chosen, and where the measured perturbation rate exceeds it, is in
docs/baselines.md.

With a force limit ``u_max`` the integrator is frozen while the output is
clipped (conditional integration, anti-windup): ``w`` would otherwise grow
during saturation and overshoot afterwards.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels, systems
from ..params import Param
from ..surface import Surface
from .base import Controller
from .limits import U_MAX_PARAM, ForceLimit
from .smc import DEFAULT_SURFACE, PAPER_SURFACE, SURFACE_PARAMS

STSMC_C = 1.0  # bound on |d rho/dt| [units of S per s²], docs/baselines.md


class SuperTwistingSMC(Controller):
    """Super-twisting SMC on the hierarchical sliding surface."""

    name = "stsmc"
    summary = "super-twisting second-order SMC on the same surface as smc (baseline beyond the paper)"
    signal_names = ("S", "ueq", "w", "u_raw")
    PARAMS = {
        **SURFACE_PARAMS,
        "C": Param(STSMC_C, "chosen", "assumed bound on |d rho / dt|, the rate of change of the lumped perturbation "
                   "of dS/dt [units of S per s^2]; the paper's scenarios with 20 % mass error measure <= 0.11 once "
                   "settled (t >= 5 s) but up to 5.2 in the first seconds; C >= 3 tilts the pendulum beyond 0.45 rad "
                   "during the 2 m reaching phase (docs/baselines.md)", check="positive"),
        "k1": Param(None, "chosen", "gain of -k1 |S|^(1/2) sign(S) [units of S^(1/2) per s]; none = 1.5 sqrt(C)",
                    check="positive", optional=True),
        "k2": Param(None, "chosen", "gain of dw/dt = -k2 sign(S) [units of S per s^2]; none = 1.1 C",
                    check="positive", optional=True),
        "u_max": U_MAX_PARAM,
    }
    DESIGNS = {"default": DEFAULT_SURFACE, "paper": PAPER_SURFACE}

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        p = self.p
        self.surf = Surface.from_params(p)
        C = float(p["C"])
        self.k1 = 1.5 * math.sqrt(C) if p["k1"] is None else float(p["k1"])
        self.k2 = 1.1 * C if p["k2"] is None else float(p["k2"])
        self.limit = ForceLimit(p["u_max"])
        surf = self.surf
        self.sc = np.array([surf.c1, surf.c2, surf.alpha1, surf.alpha2, self.yd], dtype=float)
        self.pc = systems.of(self.nominal).constants(self.nominal)
        self.u_max = self.limit.bound
        self.reset()

    def reset(self) -> None:
        self.wint = np.zeros((1, 1))  # the integrator w: one trial of the compiled law's state
        self.limit.reset()

    def surface(self) -> dict[str, float]:
        s = self.surf
        return {"c1": s.c1, "c2": s.c2, "alpha1": s.alpha1, "alpha2": s.alpha2}

    LAW_STATE = ("wint",)

    def law_spec(self) -> tuple:
        return (kernels.LAW_STSMC, kernels.law_params(kernels.LAW_STSMC, neg_k1=-self.k1, k2=self.k2, dt=self.dt,
                                                      u_max=self.u_max), self.sc, self.pc)
