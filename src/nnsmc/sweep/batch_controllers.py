"""Every controller batched across trials, with its internal state per trial.

Each class is built from the same resolved :class:`nnsmc.config.RunConfig` as
the scalar controller, and takes its constants from a scalar controller object
built the normal way (so a gain derived from the nominal plant, an LQR gain
from the Riccati equation, the RBF centres, are the very same numbers).  The
nominal plant is the same for every trial of a sweep; what is per trial is the
state: the adaptive RBF network of ``iansmc`` (weights ``W``, centres ``m``,
widths ``sigma``, shape ``(N, k)``), the NLMS weights and the previous step of
``nnsmc``, the integrator of ``stsmc``.

``__call__(t, y, y_dot, theta, theta_dot, trig=None)`` (``trig``: sin and cos of
``theta`` if already computed, :func:`trig_of`) returns the forces of the active
trials and advances the internal state exactly where the scalar ``__call__``
does, in one call of a compiled kernel (:mod:`nnsmc.sweep.kernels`, which
says what differs from the scalar arithmetic: rounding only); ``take(keep)``
drops the trials that left the batch.  ``fast()`` gives the same kernel and
arguments to the compiled MuJoCo loop (:func:`nnsmc.sweep.kernels.law`), or
``None`` while the law cannot run there (``nnsmc`` before its first call).
"""

from __future__ import annotations

import math

import numpy as np

from ..config import RunConfig
from ..runner import make_controller
from . import kernels
from .batch_model import PlantConstants, trig_of

Arr = np.ndarray

# the unused slots of fast(): every law takes the same argument types (one compiled loop)
_E1 = np.zeros(0)
_E2 = np.zeros((0, 0))
_A0 = (_E2, _E2, _E2, _E2)
_B0 = (_E1, _E1, _E1, _E1, _E1)


def _fast(kind: int, params, sc: Arr = _E1, pc: Arr = _E1, V1: Arr = _E1, V2: Arr = _E1, M2: Arr = _E2,
          A: tuple = _A0, B: tuple = _B0) -> tuple:
    return (kind, np.array(params, dtype=float), sc, pc, V1, V2, M2, A, B)


class BatchController:
    """Base class: ``stabilising`` as the scalar class, ``take`` for per-trial state."""

    name = ""
    stabilising = True
    state_names: tuple[str, ...] = ()  # per-trial arrays (first axis = trial)

    def __init__(self, cfg: RunConfig, n: int) -> None:
        self.scalar = make_controller(cfg)  # the constants come from the real thing
        self.stabilising = bool(type(self.scalar).stabilising)
        self.dt = self.scalar.dt
        self.yd = self.scalar.yd
        self.n = n

    def take(self, keep: Arr) -> None:
        for name in self.state_names:
            v = getattr(self, name)
            if isinstance(v, np.ndarray):
                setattr(self, name, v[keep])  # a fancy-indexed copy: contiguous

    def __call__(self, t: float, y: Arr, v: Arr, th: Arr, w: Arr,
                 trig: tuple[Arr, Arr] | None = None) -> Arr:  # pragma: no cover - abstract
        raise NotImplementedError

    def fast(self) -> tuple | None:
        """``(kind, P, sc, pc, V1, V2, M2, A, B)`` of :func:`nnsmc.sweep.kernels.law`, or ``None``."""
        return None


def _u_max(u_max: float | None) -> float:
    """The kernels' force limit: ``inf`` for none (the clip then changes nothing, NaN passes)."""
    return math.inf if u_max is None else float(u_max)


class _SurfaceLaw(BatchController):
    """A law on the hierarchical surface: its constants as the kernels take them."""

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        surf = c.surf
        self.sc = np.array([surf.c1, surf.c2, surf.alpha1, surf.alpha2, c.yd], dtype=float)
        p = PlantConstants.of(c.nominal)
        self.pc = np.array([p.ml, p.inertia, p.Mm_inertia, p.mlmlg, p.Mmmlg], dtype=float)
        self.phi = float(getattr(c, "phi", 1.0))
        self.use_sign = getattr(c, "switch", "sign") == "sign"


class BatchNone(BatchController):
    name = "none"

    def __call__(self, t, y, v, th, w, trig=None):
        return np.zeros_like(y)

    def fast(self):
        from .kernels import LAW_NONE

        return _fast(LAW_NONE, ())


class BatchSine(BatchController):
    name = "sine"

    def __call__(self, t, y, v, th, w, trig=None):
        c = self.scalar
        return np.full_like(y, c.amplitude * math.sin(c.omega * t))

    def fast(self):
        from .kernels import LAW_SINE

        return _fast(LAW_SINE, (self.scalar.amplitude, self.scalar.omega))


class BatchSMC(_SurfaceLaw):
    """``smc`` and ``smc-sat``: ``u = ueq - eta sw(S) / g_S`` (eq. 13)."""

    name = "smc"

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.neg_eta = -float(c.eta)
        self.u_max = _u_max(c.limit.u_max)

    def __call__(self, t, y, v, th, w, trig=None):
        out = np.empty(len(y))
        kernels.smc(self.sc, self.pc, y, v, th, w, *(trig or trig_of(th)), self.neg_eta, self.phi, self.use_sign, self.u_max, out)
        return out

    def fast(self):
        from .kernels import LAW_SMC

        return _fast(LAW_SMC, (self.neg_eta, self.phi, self.use_sign, self.u_max), self.sc, self.pc)


class BatchIANSMC(_SurfaceLaw):
    """``iansmc``: eq. 18-22 with the adaptation of eq. 29, one RBF network per trial."""

    name = "iansmc"
    state_names = ("W", "m", "sigma")

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.neg_eta = -float(c.eta)
        self.u_max = _u_max(c.limit.u_max)
        self.eta1, self.eta2, self.eta3 = float(c.eta1), float(c.eta2), float(c.eta3)
        self.sign_dt = float(c.sign * c.dt)
        self.sigma_min = float(c.sigma_min)
        # (N, k): the network of one trial is one contiguous row
        self.W = np.repeat(np.asarray(c.W, dtype=float)[None, :], n, axis=0)
        self.m = np.repeat(np.asarray(c.m, dtype=float)[None, :], n, axis=0)
        self.sigma = np.repeat(np.asarray(c.sigma, dtype=float)[None, :], n, axis=0)

    def __call__(self, t, y, v, th, w, trig=None):
        out = np.empty(len(y))
        kernels.iansmc(self.sc, self.pc, y, v, th, w, *(trig or trig_of(th)), self.neg_eta, self.phi, self.use_sign, self.u_max,
                       self.eta1, self.eta2, self.eta3, self.sign_dt, self.sigma_min,
                       self.W, self.m, self.sigma, out)
        return out

    def fast(self):
        from .kernels import LAW_IANSMC

        return _fast(LAW_IANSMC, (self.neg_eta, self.phi, self.use_sign, self.u_max, self.eta1, self.eta2, self.eta3,
                                  self.sign_dt, self.sigma_min), self.sc, self.pc,
                     A=(self.W, self.m, self.sigma, _E2))


class BatchNNSMC(_SurfaceLaw):
    """``nnsmc``: eq. 32-36 with the NLMS rule of docs/design.md §6, one network per trial."""

    name = "nnsmc"
    state_names = ("W", "prev_s", "prev_u", "prev_gs", "prev_phi", "prev_pp")

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.neg_K = -float(c.K)
        self.gamma = float(c.gamma)
        self.scale = np.asarray(c.scale, dtype=float).reshape(3)
        self.centres = np.ascontiguousarray(c.centres, dtype=float)
        self.w2 = np.asarray(c.widths, dtype=float) ** 2
        k = len(self.centres)
        self.W = np.zeros((n, k))
        self.started = False  # the scalar controller's _prev is None before its first call
        self.prev_s, self.prev_u, self.prev_gs, self.prev_pp = (np.zeros(n) for _ in range(4))
        self.prev_phi = np.zeros((n, k))

    def __call__(self, t, y, v, th, w, trig=None):
        out = np.empty(len(y))
        kernels.nnsmc(self.sc, self.pc, y, v, th, w, *(trig or trig_of(th)), self.neg_K, self.phi, self.use_sign, float(self.dt),
                      self.gamma, self.scale, self.centres, self.w2, self.started,
                      self.W, self.prev_s, self.prev_u, self.prev_gs, self.prev_phi, self.prev_pp, out)
        self.started = True
        return out

    def fast(self):
        from .kernels import LAW_NNSMC

        if not self.started:  # the first call differs (no previous step): Python makes it
            return None
        return _fast(LAW_NNSMC, (self.neg_K, self.phi, self.use_sign, float(self.dt), self.gamma, True),
                     self.sc, self.pc, V1=self.scale, V2=self.w2, M2=self.centres,
                     A=(self.W, _E2, _E2, self.prev_phi), B=(self.prev_s, self.prev_u, self.prev_gs, self.prev_pp, _E1))


class BatchLQR(BatchController):
    """``lqr``: ``u = -K e`` with the clipped position error."""

    name = "lqr"

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.k = np.asarray(c.gain, dtype=float).reshape(4)
        self.e_max = float(c.e_max)
        self.u_max = _u_max(c.limit.u_max)

    def __call__(self, t, y, v, th, w, trig=None):
        out = np.empty(len(y))
        kernels.lqr(self.k, float(self.yd), self.e_max, y, v, th, w, self.u_max, out)
        return out

    def fast(self):
        from .kernels import LAW_LQR

        return _fast(LAW_LQR, (float(self.yd), self.e_max, self.u_max), V1=self.k)


class BatchSTSMC(_SurfaceLaw):
    """``stsmc``: super-twisting on the hierarchical surface, integrator ``w`` per trial."""

    name = "stsmc"
    state_names = ("wint",)

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.neg_k1 = -float(c.k1)
        self.k2 = float(c.k2)
        self.u_max = _u_max(c.limit.u_max)
        self.wint = np.zeros(n)

    def __call__(self, t, y, v, th, w, trig=None):
        out = np.empty(len(y))
        kernels.stsmc(self.sc, self.pc, y, v, th, w, *(trig or trig_of(th)), self.neg_k1, self.k2, float(self.dt), self.u_max,
                      self.wint, out)
        return out

    def fast(self):
        from .kernels import LAW_STSMC

        return _fast(LAW_STSMC, (self.neg_k1, self.k2, float(self.dt), self.u_max), self.sc, self.pc,
                     B=(_E1, _E1, _E1, _E1, self.wint))


class BatchCompiledLaw(BatchController):
    """A user's compiled law (:func:`nnsmc.laws.compiled_law`): its own kernel over the trials, state per trial."""

    state_names = ("S",)

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.name = c.name
        self.kernel = c.batch_kernel
        self.P = c.P  # the same parameter record as the single run's
        self.S = c.initial_state(n)

    def __call__(self, t, y, v, th, w, trig=None):
        out = np.empty(len(y))
        self.kernel(float(t), y, v, th, w, self.P, self.S, out)
        return out


BATCHED: dict[str, type[BatchController]] = {
    "none": BatchNone, "sine": BatchSine, "smc": BatchSMC, "smc-sat": BatchSMC,
    "iansmc": BatchIANSMC, "nnsmc": BatchNNSMC, "lqr": BatchLQR, "stsmc": BatchSTSMC,
}


def _batched_class(name: str) -> type[BatchController] | None:
    from ..controllers.registry import controller_class

    cls = controller_class(name)  # a plugin cannot take a built-in name (the registry refuses)
    if name in BATCHED:
        return BATCHED[name]
    if getattr(cls, "batch_kernel", None) is not None:
        return BatchCompiledLaw
    return None


def compiled_law_of(name: str) -> bool:
    """True when ``name`` runs batched in one compiled kernel per step; False: the sweep runs it per trial."""
    return _batched_class(name) is not None


def make_batch_controller(cfg: RunConfig, n: int) -> BatchController:
    """The batched controller of ``cfg`` for ``n`` trials (nominal plant only, as the scalar one)."""
    cls = _batched_class(cfg.controller)
    if cls is None:
        raise ValueError(f"controller {cfg.controller!r} has no compiled law (the sweep runs it per trial)")
    return cls(cfg, n)
