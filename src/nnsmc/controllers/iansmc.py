"""Indirect adaptive RBF-network sliding-mode control (IANSMC), eq. 18-22 and 29.

    u = ueq + (-Psi_bar - eta · sw(S)) / (alpha1 b1 + alpha2 b2)      (eq. 18, 21-22)
    Psi_bar = W · phi(S),  phi_j(S) = exp(-(S - m_j)² / sigma_j²)      (eq. 15, 19)

with nominal ``f, b`` only (docs/paper.md §3: eq. 18's ``b1, b2`` are nominal too).  The
network estimates the lumped uncertainty ``Psi`` of eq. 17 and adapts online by
eq. 29 with the sign that makes eq. 31 cancel (docs/paper.md §3: the printed one does not):

    dW_j/dt     = +eta1 · S · phi_j
    dm_j/dt     = +eta2 · S · W_j · d phi_j / d m_j
    dsigma_j/dt = +eta3 · S · W_j · d phi_j / d sigma_j

``adapt_sign = "printed"`` flips all three (eq. 29 as printed).  The laws are
integrated with explicit Euler at the control period; widths are kept above
``sigma_min`` (a projection the paper does not state; without it a width can
cross zero and the basis becomes undefined).  The law is :func:`nnsmc.kernels.iansmc_one`,
the one the batched sweep runs.
"""

from __future__ import annotations

import numpy as np

from .. import kernels
from ..params import Param
from .limits import U_MAX_PARAM
from .tuned import Tunable, tuned_design
from .smc import DEFAULT_SURFACE, PAPER_SURFACE, SMC_ETA, SURFACE_PARAMS, HierarchicalSMC


class IANSMC(HierarchicalSMC):
    """Indirect adaptive neural-network SMC."""

    name = "iansmc"
    summary = "indirect adaptive RBF-network SMC (W, centres, widths adapted online), eq. 18-29"
    signal_names = ("S", "ueq", "usw", "psi_bar", "w_norm", "m_mean", "sigma_mean")
    PARAMS = {
        **SURFACE_PARAMS,
        "eta": Param(1.0, "chosen", "switching gain eta of eq. 18; half of SMC's since the network carries part of the uncertainty", check="positive"),
        "phi": Param(0.05, "chosen", "boundary-layer half-width when switch = sat", check="positive"),
        "switch": Param("sat", "chosen", "switching function: sign (eq. 18 as printed) or sat(S/phi)", kind="str", choices=("sign", "sat")),
        "eta1": Param(1.0, "chosen", "adaptation gain of the weights W (larger values over-learn during the reaching phase, see docs/design.md)", check="positive"),
        "eta2": Param(1.0, "chosen", "adaptation gain of the centres m", check="nonneg"),
        "eta3": Param(1.0, "chosen", "adaptation gain of the widths sigma", check="nonneg"),
        "rbf_nodes": Param(5, "chosen", "number k of hidden nodes (at most 10 000: a node costs a few ns a step, "
                           "and more would make a 20 s run take many minutes)", kind="int", check="positive", high=10_000),
        "rbf_span": Param(1.0, "chosen", "initial centres evenly spaced on [-span, span] (units of S)", check="positive"),
        "rbf_width": Param(0.5, "chosen", "initial width sigma of every node (units of S)", check="positive"),
        "rbf_w0": Param(0.0, "chosen", "initial weight of every node (no offline learning)"),
        "sigma_min": Param(0.05, "chosen", "projection: widths never shrink below this", check="positive"),
        "adapt_sign": Param("proof", "chosen", "sign of eq. 29: proof (makes eq. 31 cancel) or printed", kind="str", choices=("proof", "printed")),
        "u_max": U_MAX_PARAM,
    }
    # docs/fairness.md: SMC's reaching gain, then one tuning procedure for the network (nnsmc tune)
    FAIR = {"eta": (SMC_ETA, "chosen")}
    TUNE = {
        "eta1": Tunable(0.01, 1000.0, log=True),
        "eta2": Tunable(0.001, 100.0, log=True),
        "eta3": Tunable(0.001, 100.0, log=True),
        "rbf_nodes": Tunable(3, 15, integer=True),
        "rbf_span": Tunable(0.05, 2.0, log=True),
        "rbf_width": Tunable(0.02, 1.0, log=True),
    }
    DESIGNS = {"default": DEFAULT_SURFACE, "paper": PAPER_SURFACE}
    if (_tuned := tuned_design("iansmc", DEFAULT_SURFACE, FAIR)) is not None:
        DESIGNS["tuned"] = _tuned

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        p = self.p
        self.eta1, self.eta2, self.eta3 = float(p["eta1"]), float(p["eta2"]), float(p["eta3"])
        self.sign = 1.0 if p["adapt_sign"] == "proof" else -1.0
        self.sigma_min = float(p["sigma_min"])
        self.reset()

    def reset(self) -> None:
        """The network's initial weights, centres and widths, each (1, k): one trial of the compiled law's state."""
        self.limit.reset()
        k = int(self.p["rbf_nodes"])
        span = float(self.p["rbf_span"])
        self.W = np.full((1, k), float(self.p["rbf_w0"]))
        self.m = (np.linspace(-span, span, k) if k > 1 else np.zeros(1))[None, :].copy()
        self.sigma = np.full((1, k), float(self.p["rbf_width"]))

    LAW_STATE = ("W", "m", "sigma")

    def law_spec(self) -> tuple:
        return (kernels.LAW_IANSMC,
                kernels.law_params(kernels.LAW_IANSMC, neg_eta=-self.eta, phi=self.phi, use_sign=self.use_sign,
                                   u_max=self.u_max, eta1=self.eta1, eta2=self.eta2, eta3=self.eta3,
                                   sign_dt=self.sign * self.dt, sigma_min=self.sigma_min),
                self.sc, self.pc)
