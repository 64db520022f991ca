"""Every controller batched across trials: its compiled law (:mod:`nnsmc.kernels`) with one state per trial.

A batched controller is built from the same resolved :class:`nnsmc.config.RunConfig`
as the scalar one, and *is* the scalar one for many trials: it takes the scalar
controller's constants (the surface, the nominal plant's products, an LQR gain from
the Riccati equation, the RBF centres: the very same arrays) and repeats its state
(the adaptive network of ``iansmc`` and ``nnsmc``, the integrator of ``stsmc``,
LQR's running cost) once per trial, first axis = trial.  Both call the same kernel,
so a trial's forces and states are its single run's, bit for bit.

``__call__(t, y, y_dot, theta, theta_dot, trig=None)`` (``trig``: sin and cos of
``theta`` if already computed) returns the forces of the active trials;
``take(keep)`` drops the trials that left the batch; ``fast()`` gives the same
kernel and arguments to the compiled MuJoCo loop (:func:`nnsmc.kernels.law`), or
``None`` while the law cannot run there (``nnsmc`` before its first call, a user's
compiled law).
"""

from __future__ import annotations

import numpy as np

from .. import kernels
from ..config import RunConfig
from ..laws import run_kernel
from ..runner import make_controller
from ..plants.analytic import trig_of

Arr = np.ndarray

# the unused slots of fast(): every law takes the same argument types (one compiled loop)
_E1 = np.zeros(0)
_E2 = np.zeros((0, 0))
_A0 = (_E2, _E2, _E2, _E2)


def _fast(kind: int, params, sc: Arr = _E1, pc: Arr = _E1, V1: Arr = _E1, V2: Arr = _E1, M2: Arr = _E2,
          A: tuple = _A0) -> tuple:
    return (kind, np.array(params, dtype=float), sc, pc, V1, V2, M2, (A + _A0)[:4])


def _per_trial(a: Arr, n: int) -> Arr:
    """The scalar controller's state ``a`` (its law's state for one trial, first axis 1) for ``n`` trials."""
    return np.repeat(np.asarray(a), n, axis=0)


class BatchController:
    """Base class: the scalar controller (``scalar``), ``stabilising`` as its class, ``take`` for the state."""

    name = ""
    state_names: tuple[str, ...] = ()  # per-trial arrays (first axis = trial)

    def __init__(self, cfg: RunConfig, n: int) -> None:
        self.scalar = c = make_controller(cfg)  # the constants come from the real thing
        self.stabilising = bool(type(c).stabilising)
        self.dt, self.yd, self.n = c.dt, c.yd, n
        for name in self.state_names:
            setattr(self, name, _per_trial(getattr(c, name), n))

    def take(self, keep: Arr) -> None:
        for name in self.state_names:
            setattr(self, name, getattr(self, name)[keep])  # a fancy-indexed copy: contiguous

    def __call__(self, t: float, y: Arr, v: Arr, th: Arr, w: Arr,
                 trig: tuple[Arr, Arr] | None = None) -> Arr:  # pragma: no cover - abstract
        raise NotImplementedError

    def fast(self) -> tuple | None:
        """``(kind, P, sc, pc, V1, V2, M2, A)`` of :func:`nnsmc.kernels.law`, or ``None``."""
        return None


class BatchNone(BatchController):
    name = "none"

    def __call__(self, t, y, v, th, w, trig=None):
        return np.zeros_like(y)

    def fast(self):
        return _fast(kernels.LAW_NONE, ())


class BatchSine(BatchController):
    name = "sine"

    def __call__(self, t, y, v, th, w, trig=None):
        return np.full_like(y, kernels.sine_force(self.scalar.amplitude, self.scalar.omega, t))

    def fast(self):
        return _fast(kernels.LAW_SINE, (self.scalar.amplitude, self.scalar.omega))


class BatchSMC(BatchController):
    """``smc`` and ``smc-sat``: ``u = ueq - eta sw(S) / g_S`` (eq. 13)."""

    name = "smc"

    def __call__(self, t, y, v, th, w, trig=None):
        c, out = self.scalar, np.empty(len(y))
        kernels.smc(c.sc, c.pc, y, v, th, w, *(trig or trig_of(th)), -c.eta, c.phi, c.use_sign, c.u_max, out)
        return out

    def fast(self):
        c = self.scalar
        return _fast(kernels.LAW_SMC, (-c.eta, c.phi, c.use_sign, c.u_max), c.sc, c.pc)


class BatchIANSMC(BatchController):
    """``iansmc``: eq. 18-22 with the adaptation of eq. 29, one RBF network per trial."""

    name = "iansmc"
    state_names = ("W", "m", "sigma")

    def _params(self) -> tuple:
        c = self.scalar
        return (-c.eta, c.phi, c.use_sign, c.u_max, c.eta1, c.eta2, c.eta3, c.sign * c.dt, c.sigma_min)

    def __call__(self, t, y, v, th, w, trig=None):
        c, out = self.scalar, np.empty(len(y))
        kernels.iansmc(c.sc, c.pc, y, v, th, w, *(trig or trig_of(th)), *self._params(),
                       self.W, self.m, self.sigma, out)
        return out

    def fast(self):
        c = self.scalar
        return _fast(kernels.LAW_IANSMC, self._params(), c.sc, c.pc, A=(self.W, self.m, self.sigma, _E2))


class BatchNNSMC(BatchController):
    """``nnsmc``: eq. 32-36 with the NLMS rule of docs/design.md §6, one network per trial."""

    name = "nnsmc"
    state_names = ("W", "prev", "prev_phi")

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        self.started = False  # the scalar controller's state before its first call

    def __call__(self, t, y, v, th, w, trig=None):
        c, out = self.scalar, np.empty(len(y))
        kernels.nnsmc(c.sc, c.pc, y, v, th, w, *(trig or trig_of(th)), -c.K, c.phi, c.use_sign, c.dt,
                      c.gamma, c.scale, c.centres, c.w2, self.started, self.W, self.prev, self.prev_phi, out)
        self.started = True
        return out

    def fast(self):
        c = self.scalar
        if not self.started:  # the first call differs (no previous step): Python makes it
            return None
        return _fast(kernels.LAW_NNSMC, (-c.K, c.phi, c.use_sign, c.dt, c.gamma, True),
                     c.sc, c.pc, V1=c.scale, V2=c.w2, M2=c.centres, A=(self.W, self.prev, self.prev_phi))


class BatchLQR(BatchController):
    """``lqr``: ``u = -K e`` with the clipped position error, and its running cost per trial."""

    name = "lqr"
    state_names = ("cost",)

    def __call__(self, t, y, v, th, w, trig=None):
        c, out = self.scalar, np.empty(len(y))
        kernels.lqr(c.gain, c.yd, c.e_max, y, v, th, w, c.u_max, c.q_arr, c.r, c.dt, self.cost, out)
        return out

    def fast(self):
        c = self.scalar
        return _fast(kernels.LAW_LQR, (c.yd, c.e_max, c.u_max, c.r, c.dt), V1=c.gain, V2=c.q_arr, A=(self.cost,))


class BatchSTSMC(BatchController):
    """``stsmc``: super-twisting on the hierarchical surface, integrator per trial."""

    name = "stsmc"
    state_names = ("wint",)

    def __call__(self, t, y, v, th, w, trig=None):
        c, out = self.scalar, np.empty(len(y))
        kernels.stsmc(c.sc, c.pc, y, v, th, w, *(trig or trig_of(th)), -c.k1, c.k2, c.dt, c.u_max, self.wint, out)
        return out

    def fast(self):
        c = self.scalar
        return _fast(kernels.LAW_STSMC, (-c.k1, c.k2, c.dt, c.u_max), c.sc, c.pc, A=(self.wint,))


class BatchCompiledLaw(BatchController):
    """A user's compiled law (:func:`nnsmc.laws.compiled_law`): its own kernel over the trials, state per trial."""

    state_names = ("S",)

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        self.name = self.scalar.name
        self.S = self.scalar.initial_state(n)  # a record per trial, at its initial values

    def __call__(self, t, y, v, th, w, trig=None):
        c, out = self.scalar, np.empty(len(y))
        run_kernel(c, float(t), y, v, th, w, c.P, self.S, out)  # the single run's parameter record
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
