"""Every controller vectorised across trials, with its internal state per trial.

Each class is built from the same resolved :class:`nnsmc.config.RunConfig` as
the scalar controller, and takes its constants from a scalar controller object
built the normal way (so a gain derived from the nominal plant, an LQR gain
from the Riccati equation, the RBF centres, are the very same numbers).  The
nominal plant is the same for every trial of a sweep; what is per trial is the
state: the adaptive RBF network of ``iansmc`` (weights ``W``, centres ``m``,
widths ``sigma``, shape ``(k, N)``), the NLMS weights and the previous step of
``nnsmc``, the integrator ``w`` of ``stsmc``.

``__call__(t, y, y_dot, theta, theta_dot)`` returns the forces of the active
trials and advances the internal state exactly where the scalar ``__call__``
does; ``take(keep)`` drops the trials that left the batch.  The arithmetic
follows the scalar code operation by operation.  Two differences remain:
network outputs ``W·phi`` are summed node by node, where the scalar code calls
a BLAS dot product (whose order of summation is its own), and numpy's ``exp``
may differ from ``math.exp`` in the last bit (the scalar RBF code uses numpy's
too).  Both are at the level of rounding (docs/sweeps.md gives the measured
batch-vs-single differences).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..config import RunConfig
from ..runner import make_controller
from .batch_model import PlantConstants, terms

Arr = np.ndarray


class BatchController:
    """Base class: ``stabilising`` as the scalar class, ``take`` for per-trial state."""

    name = ""
    stabilising = True
    state_names: tuple[str, ...] = ()  # per-trial arrays (last axis = trial)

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
                setattr(self, name, v[..., keep])

    def __call__(self, t: float, y: Arr, v: Arr, th: Arr, w: Arr,
                 trig: tuple[Arr, Arr] | None = None) -> Arr:  # pragma: no cover - abstract
        raise NotImplementedError


def _clip(x: Arr, lo: float, hi: float) -> Arr:
    """``min(max(x, lo), hi)``; NaN passes through (cheaper than np.clip on small arrays)."""
    return np.minimum(np.maximum(x, lo), hi)


def _limit(u: Arr, u_max: float | None) -> Arr:
    """:class:`nnsmc.controllers.limits.ForceLimit` without the counts (NaN passes through)."""
    return u if u_max is None else _clip(u, -u_max, u_max)


class _Surface:
    """``(S, ueq, g_S)`` of :meth:`nnsmc.surface.Surface.equivalent` for the nominal plant."""

    def __init__(self, surf: Any, nominal: Any, yd: float) -> None:
        self.c1, self.c2, self.a1, self.a2 = surf.c1, surf.c2, surf.alpha1, surf.alpha2
        self.p = PlantConstants.of(nominal)
        self.yd = yd

    def __call__(self, y: Arr, v: Arr, th: Arr, w: Arr, trig: tuple[Arr, Arr] | None = None) -> tuple[Arr, Arr, Arr]:
        f1, f2, b1, q = terms(self.p, th, w, trig)  # q = -b2
        a1, a2, c1, c2 = self.a1, self.a2, self.c1, self.c2
        s = a1 * (c1 * (y - self.yd) + v) + a2 * (c2 * th + w)
        gs = a1 * b1 - a2 * q  # a1 b1 + a2 b2, bit for bit
        ueq = -(a1 * (c1 * v + f1) + a2 * (c2 * w + f2)) / gs
        return s, ueq, gs


def _dot(W: Arr, phi: Arr) -> Arr:
    """``W_j · phi_j`` summed over the nodes (axis 0) for every trial, node after node.

    For a C-contiguous ``(k, N)`` product numpy's ``sum(axis=0)`` adds the rows in
    order (``((p0 + p1) + p2) + ...``) whatever ``N`` is, except for ``N = 1``,
    where the array is one contiguous vector and numpy sums it pairwise; that
    case takes the explicit loop, so a trial gets the same bits alone (a replay,
    or the last survivor of a batch) as among others (the tests check it).
    The scalar controllers' BLAS dot product has an order of its own: the
    difference from them is rounding.
    """
    p = W * phi
    if p.shape[1] != 1:
        return p.sum(axis=0)
    acc = p[0].copy()
    for j in range(1, p.shape[0]):
        acc += p[j]
    return acc


def _switch(kind: str, s: Arr, phi: float) -> Arr:
    """``sign(S)`` or ``sat(S / phi)`` (:func:`nnsmc.controllers.smc.switching`)."""
    return np.sign(s) if kind == "sign" else _clip(s / phi, -1.0, 1.0)


class BatchNone(BatchController):
    name = "none"

    def __call__(self, t, y, v, th, w, trig=None):
        return np.zeros_like(y)


class BatchSine(BatchController):
    name = "sine"

    def __call__(self, t, y, v, th, w, trig=None):
        c = self.scalar
        return np.full_like(y, c._a * math.sin(c._w * t))


class BatchSMC(BatchController):
    """``smc`` and ``smc-sat``: ``u = ueq - eta sw(S) / g_S`` (eq. 13)."""

    name = "smc"

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.surf = _Surface(c.surf, c.nominal, c.yd)
        self.neg_eta = -c.eta
        self.phi = c.phi
        self.switch = c.switch
        self.u_max = c.limit.u_max

    def __call__(self, t, y, v, th, w, trig=None):
        s, ueq, gs = self.surf(y, v, th, w, trig)
        usw = self.neg_eta * _switch(self.switch, s, self.phi) / gs
        return _limit(ueq + usw, self.u_max)


class BatchIANSMC(BatchController):
    """``iansmc``: eq. 18-22 with the adaptation of eq. 29, one RBF network per trial."""

    name = "iansmc"
    state_names = ("W", "m", "sigma")

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.surf = _Surface(c.surf, c.nominal, c.yd)
        self.neg_eta = -c.eta
        self.phi = c.phi
        self.switch = c.switch
        self.u_max = c.limit.u_max
        self.eta1, self.eta2, self.eta3 = c.eta1, c.eta2, c.eta3
        self.sign_dt = c.sign * c.dt
        self.sigma_min = c.sigma_min
        # (k, N): node j of every trial is one contiguous row
        self.W = np.repeat(c.W[:, None], n, axis=1)
        self.m = np.repeat(c.m[:, None], n, axis=1)
        self.sigma = np.repeat(c.sigma[:, None], n, axis=1)

    def __call__(self, t, y, v, th, w, trig=None):
        s, ueq, gs = self.surf(y, v, th, w, trig)
        # basis_scalar(s, m, sigma)
        diff = s - self.m
        w2 = self.sigma * self.sigma
        phi = np.exp(-diff * diff / w2)
        W = self.W
        psi_bar = _dot(W, phi)
        usw = self.neg_eta * _switch(self.switch, s, self.phi) / gs
        u = ueq - psi_bar / gs + usw
        # adapt(s, phi, dm, ds): explicit Euler of eq. 29
        g = self.sign_dt * s
        self.W = W + g * self.eta1 * phi
        if self.eta2:
            dm = phi * 2.0 * diff / w2
            self.m = self.m + g * self.eta2 * W * dm
        if self.eta3:
            ds = phi * 2.0 * diff * diff / (w2 * self.sigma)
            self.sigma = np.maximum(self.sigma + g * self.eta3 * W * ds, self.sigma_min)
        return _limit(u, self.u_max)


class BatchNNSMC(BatchController):
    """``nnsmc``: eq. 32-36 with the NLMS rule of docs/design.md §6, one network per trial."""

    name = "nnsmc"
    state_names = ("W", "prev_s", "prev_u", "prev_gs", "prev_phi", "prev_pp")

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.surf = _Surface(c.surf, c.nominal, c.yd)
        self.neg_K = -c.K
        self.phi = c.phi
        self.switch = c.switch
        self.gamma = c.gamma
        self.scale = tuple(float(v) for v in c.scale)
        self.centres = [c.centres[:, d][:, None] for d in range(3)]  # (k, 1) each
        self.w2 = (c.widths**2)[:, None]
        k = len(c.centres)
        # The centres are a grid (itertools.product order) and the widths equal: the squared
        # distance of node (i, j, l) is a_i + b_j + c_l, summed in the einsum's order from 3
        # values per dimension, so phi costs 3 operations on (k, N) instead of 11.
        per = int(c.p["rbf_per_dim"])
        axes = [np.unique(c.centres[:, d]) for d in range(3)]
        self.grid = None
        if all(len(a) == per for a in axes) and np.all(c.widths == c.widths[0]):
            from ..controllers.rbf import grid_centres

            if np.array_equal(grid_centres((1.0, 1.0, 1.0), per), c.centres):
                self.grid = [a[:, None] for a in axes]
                self.w2s = float(c.widths[0] ** 2)
        self.W = np.zeros((k, n))
        self.started = False  # the scalar controller's _prev is None before its first call
        self.prev_s = self.prev_u = self.prev_gs = self.prev_pp = np.zeros(n)
        self.prev_phi = np.zeros((k, n))

    def features(self, v: Arr, th: Arr, w: Arr) -> Arr:
        """``basis(z * scale, centres, widths)``, (k, N), with the einsum's order d0² + d1² + d2²."""
        if self.grid is None:
            d0 = v * self.scale[0] - self.centres[0]
            d1 = th * self.scale[1] - self.centres[1]
            d2 = w * self.scale[2] - self.centres[2]
            return np.exp(-(d0 * d0 + d1 * d1 + d2 * d2) / self.w2)
        n = len(v)
        sq = []
        for x, sc, cen in zip((v, th, w), self.scale, self.grid):
            d = x * sc - cen  # (per, N)
            sq.append(-(d * d))  # -(a + b + c) == (-a) + (-b) + (-c) exactly
        per = len(self.grid[0])
        tot = (sq[0][:, None, None, :] + sq[1][None, :, None, :]) + sq[2][None, None, :, :]
        return np.exp(tot.reshape(per**3, n) / self.w2s)

    def __call__(self, t, y, v, th, w, trig=None):
        s, ueq, gs = self.surf(y, v, th, w, trig)
        phi = self.features(v, th, w)
        sgn = np.where(gs > 0, 1.0, -1.0)
        usw = self.neg_K * _switch(self.switch, s, self.phi) * sgn
        if self.started:
            target = self.prev_u - (s - self.prev_s) / (self.dt * self.prev_gs)
            err = target - _dot(self.W, self.prev_phi)
            self.W = self.W + (self.gamma * err / (self.prev_pp + 1e-9)) * self.prev_phi
        u = _dot(self.W, phi) + usw
        self.started = True
        self.prev_s, self.prev_u, self.prev_gs, self.prev_phi = s, u, gs, phi
        self.prev_pp = _dot(phi, phi)  # phi0 @ phi0 of the next step
        return u


class BatchLQR(BatchController):
    """``lqr``: ``u = -K e`` with the clipped position error."""

    name = "lqr"

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.k = c._k
        self.e_max = c.e_max
        self.u_max = c.limit.u_max

    def __call__(self, t, y, v, th, w, trig=None):
        k = self.k
        e0 = y - self.yd
        ec = _clip(e0, -self.e_max, self.e_max) if self.e_max != math.inf else e0
        u_raw = -(k[0] * ec + k[1] * v + k[2] * th + k[3] * w)
        return _limit(u_raw, self.u_max)


class BatchSTSMC(BatchController):
    """``stsmc``: super-twisting on the hierarchical surface, integrator ``w`` per trial."""

    name = "stsmc"
    state_names = ("wint",)

    def __init__(self, cfg: RunConfig, n: int) -> None:
        super().__init__(cfg, n)
        c = self.scalar
        self.surf = _Surface(c.surf, c.nominal, c.yd)
        self.neg_k1 = -c.k1
        self.k2 = c.k2
        self.u_max = c.limit.u_max
        self.wint = np.zeros(n)

    def __call__(self, t, y, v, th, w, trig=None):
        s, ueq, gs = self.surf(y, v, th, w, trig)
        sg = np.sign(s)
        wi = self.wint
        vv = self.neg_k1 * np.sqrt(np.abs(s)) * sg + wi
        u_raw = ueq + vv / gs
        u = _limit(u_raw, self.u_max)
        step = wi - self.k2 * sg * self.dt
        self.wint = step if self.u_max is None else np.where(u == u_raw, step, wi)
        return u


BATCHED: dict[str, type[BatchController]] = {
    "none": BatchNone, "sine": BatchSine, "smc": BatchSMC, "smc-sat": BatchSMC,
    "iansmc": BatchIANSMC, "nnsmc": BatchNNSMC, "lqr": BatchLQR, "stsmc": BatchSTSMC,
}


def make_batch_controller(cfg: RunConfig, n: int) -> BatchController:
    """The batched controller of ``cfg`` for ``n`` trials (nominal plant only, as the scalar one)."""
    return BATCHED[cfg.controller](cfg, n)
