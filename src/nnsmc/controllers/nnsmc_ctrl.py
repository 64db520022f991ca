"""NN sliding-mode control (NNSMC), eq. 32-36.

    u = ueq_NN(z) - K · sw(S) · sign(g_S)          (eq. 34-36)

An RBF network learns the equivalent control online from the state; the paper
gives neither the input nor the learning rule, so (docs/design.md):

* input ``z = (e2, e3, e4) = (y_dot, theta, theta_dot)``: eq. 8's ueq depends on
  exactly these (not on e1), scaled by the ``rbf_span_*`` and laid on a regular
  grid of ``rbf_per_dim`` centres per dimension;
* target: the equivalent control the *true* plant needed over the last step,
  measured from the sliding variable.  ``Ṡ = g_S (u - ueq)`` gives
  ``ueq_meas = u_{k-1} - (S_k - S_{k-1}) / (dt g_S0)``, with the nominal ``g_S0``
  (the only model knowledge used; a 20 % error in it biases the target by
  20 % of ``u - ueq``, which vanishes on the surface).  Unlike eq. 8 on the
  nominal model, this target contains the mass error and the disturbances;
* rule: normalised least mean squares, ``W += gamma e phi / (|phi|² + 1e-9)``,
  ``e = ueq_meas - W·phi``, stable for ``0 < gamma < 2`` (per step).

``target = model`` is the variant the paper's Fig. 14 implies ("ueq and ueqNN almost
coincide", ueq being eq. 8): the same rule on the current step's basis with the nominal
model's ``ueq`` as the target, so the network learns the model's equivalent control and
none of the mass error or the disturbances (docs/fairness.md §6).

``sign(g_S)`` makes ``-K sw(S)`` push S towards zero for either sign of the
surface weights; for the default design ``g_S > 0`` near upright and the term is
the paper's ``-K sw(S)``.  The weights start at zero (no offline phase).  The
model-based ``ueq`` (eq. 8 on the nominal model) is computed only as a signal,
for Fig. 14; it is never applied.
"""

from __future__ import annotations

import numpy as np

from .. import kernels, systems
from ..params import Param
from .base import Controller
from .rbf import grid_centres
from .smc import DEFAULT_SURFACE, PAPER_SURFACE, SMC_ETA, SURFACE_PARAMS, default_gain_at_upright
from ..surface import Surface
from .tuned import Tunable, tuned_design


class NNSMC(Controller):
    """NN-equivalent-control sliding-mode controller."""

    name = "nnsmc"
    summary = "RBF network learns the equivalent control online, plus -K sw(S), eq. 32-36"
    signal_names = ("S", "ueq", "ueq_nn", "usw", "w_norm")
    PARAMS = {
        **SURFACE_PARAMS,
        "K": Param(80.0, "chosen", "switching gain K of eq. 34 [N]; default design: SMC's eta / g_S(0), the same switching authority as SMC", check="positive"),
        "phi": Param(0.05, "chosen", "boundary-layer half-width when switch = sat", check="positive"),
        "switch": Param("sat", "chosen", "switching function: sign (eq. 34 as printed) or sat(S/phi)", kind="str", choices=("sign", "sat")),
        "gamma": Param(0.1, "chosen", "NLMS step size per control step, 0 < gamma < 2 (time constant ~ dt/gamma)", check="positive"),
        "rbf_per_dim": Param(3, "chosen", "centres per input dimension (k = per_dim³ nodes; at most 21: 9261 nodes)",
                             kind="int", check="positive", high=21),
        "rbf_span_ydot": Param(1.0, "chosen", "centres of y_dot on [-span, span] [m/s]", check="positive"),
        "rbf_span_theta": Param(0.3, "chosen", "centres of theta on [-span, span] [rad]", check="positive"),
        "rbf_span_thetadot": Param(1.5, "chosen", "centres of theta_dot on [-span, span] [rad/s]", check="positive"),
        "rbf_width": Param(1.0, "chosen", "width of every node in the scaled input (z / span)", check="positive"),
        "target": Param("measured", "chosen", "what the network learns: measured (the ueq the true plant needed over "
                        "the last step) or model (eq. 8 on the nominal model, the paper's Fig. 14 read literally)",
                        kind="str", choices=("measured", "model")),
    }
    # docs/fairness.md: K already gives SMC's switching authority; one tuning procedure for the network
    FAIR: dict = {}
    TUNE = {
        "gamma": Tunable(0.001, 1.0, log=True),
        "rbf_per_dim": Tunable(2, 5, integer=True),
        "rbf_span_ydot": Tunable(0.2, 3.0, log=True),
        "rbf_span_theta": Tunable(0.05, 1.0, log=True),
        "rbf_span_thetadot": Tunable(0.3, 5.0, log=True),
        "rbf_width": Tunable(0.2, 3.0, log=True),
    }
    DESIGNS = {"default": {**DEFAULT_SURFACE, "K": (lambda p: round(SMC_ETA / default_gain_at_upright(p), 6), "chosen")},
               "paper": PAPER_SURFACE}
    if (_tuned := tuned_design("nnsmc", DESIGNS["default"], FAIR)) is not None:
        DESIGNS["tuned"] = _tuned

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        p = self.p
        self.surf = Surface.from_params(p)
        self.K = float(p["K"])
        self.phi = float(p["phi"])
        self.switch = p["switch"]
        self.gamma = float(p["gamma"])
        self.scale = 1.0 / np.array([p["rbf_span_ydot"], p["rbf_span_theta"], p["rbf_span_thetadot"]], dtype=float)
        self.centres = np.ascontiguousarray(grid_centres((1.0, 1.0, 1.0), int(p["rbf_per_dim"])))
        self.widths = np.full(len(self.centres), float(p["rbf_width"]))
        # the compiled law's constants (nnsmc.kernels.nnsmc_one), shared with the batched sweep
        surf = self.surf
        self.sc = np.array([surf.c1, surf.c2, surf.alpha1, surf.alpha2, self.yd], dtype=float)
        self.pc = systems.of(self.nominal).constants(self.nominal)
        self.use_sign = self.switch == "sign"
        self.model_target = p["target"] == "model"
        self.w2 = self.widths ** 2
        self.reset()

    def surface(self) -> dict[str, float]:
        s = self.surf
        return {"c1": s.c1, "c2": s.c2, "alpha1": s.alpha1, "alpha2": s.alpha2}

    def reset(self) -> None:
        """No weights, no previous step: one trial (first axis) of the compiled law's state."""
        k = len(self.centres)
        self.W = np.zeros((1, k))
        self.started = False  # the first call has no previous step to learn from
        self.prev = np.zeros((1, 4))  # S, u, g_S, phi.phi of the previous step
        self.prev_phi = np.zeros((1, k))

    LAW_STATE = ("W", "prev", "prev_phi")

    def law_spec(self) -> tuple:
        return (kernels.LAW_NNSMC, kernels.law_params(kernels.LAW_NNSMC, neg_K=-self.K, phi=self.phi,
                                                      use_sign=self.use_sign, dt=self.dt, gamma=self.gamma,
                                                      started=self.started, model_target=self.model_target),
                self.sc, self.pc, self.scale, self.w2, self.centres)

    def fast(self) -> tuple | None:
        # the first call has no previous step to learn from: the runner makes it in Python
        return super().fast() if self.started else None

    def law_called(self) -> None:
        if not self.started:
            self.started = True
            self._law_cache = None  # the law's constants say "started" from now on
