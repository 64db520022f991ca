"""Every controller batched across trials: its compiled law (:mod:`nnsmc.kernels`) with one state per trial.

A batched controller is built from the same resolved :class:`nnsmc.config.RunConfig`
as the scalar one, and *is* the scalar one for many trials: it takes the scalar
controller's law (:meth:`~nnsmc.controllers.Controller.law_spec`: its kind and
constants, the very same arrays) and repeats its state (``LAW_STATE``: the adaptive
network of ``iansmc`` and ``nnsmc``, the integrator of ``stsmc``, LQR's running cost)
once per trial, first axis = trial.  Both call the same kernel, so a trial's forces
and states are its single run's, bit for bit.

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
from ..controllers.base import law_arguments
from ..laws import run_kernel
from ..runner import make_controller
from ..plants.analytic import trig_of

Arr = np.ndarray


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
        self.state_names = self.state_names or type(c).LAW_STATE
        for name in self.state_names:
            setattr(self, name, _per_trial(getattr(c, name), n))

    def take(self, keep: Arr) -> None:
        for name in self.state_names:
            setattr(self, name, getattr(self, name)[keep])  # a fancy-indexed copy: contiguous

    def __call__(self, t: float, y: Arr, v: Arr, th: Arr, w: Arr,
                 trig: tuple[Arr, Arr] | None = None) -> Arr:  # pragma: no cover - abstract
        raise NotImplementedError

    def fast(self) -> tuple | None:
        """``(kind, P, sc, pc, V1, V2, M2, A)`` of :func:`nnsmc.kernels.law`, or ``None`` (Python only)."""
        return None


class BatchLaw(BatchController):
    """A controller's compiled law (:meth:`~nnsmc.controllers.Controller.law_spec`) for every trial:
    :func:`nnsmc.kernels.law` with the constants of the scalar controller and a state per trial."""

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        self.name = self.scalar.name
        self._args: tuple | None = None  # built once per state arrays (take) and after the first call
        self._called = False

    def _arguments(self) -> tuple:
        if self._args is None:
            self._args = law_arguments(self.scalar.law_spec(), [getattr(self, name) for name in self.state_names])
        return self._args

    def take(self, keep: Arr) -> None:
        super().take(keep)
        self._args = None  # new state arrays

    def __call__(self, t, y, v, th, w, trig=None):
        out = np.empty(len(y))
        kernels.law(*self._arguments(), t, y, v, th, w, *(trig or trig_of(th)), out)
        if not self._called:  # e.g. nnsmc's first call is behind it: its constants change once
            self._called = True
            self.scalar.law_called()
            self._args = None
        return out

    def fast(self):
        # None while the scalar law cannot run compiled (nnsmc before its first call)
        return None if self.scalar.fast() is None else self._arguments()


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


def _batched_class(name: str) -> type[BatchController] | None:
    from ..controllers.registry import controller_class

    cls = controller_class(name)
    if cls.has_compiled_law():
        return BatchLaw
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
