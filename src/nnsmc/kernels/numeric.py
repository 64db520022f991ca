"""The compiled core's arithmetic helpers, with numpy's semantics for a bad value.

:data:`JIT` is every kernel's numba options: cached machine code (:mod:`nnsmc.kernels.cache`
says when it is dropped), no GIL, and ``error_model="numpy"`` (``x / 0`` gives inf or NaN, as
numpy).  :func:`sign`, :func:`clip` and :func:`maximum` are numpy's ``sign``, ``clip`` and
``maximum`` of one float, NaN passing through, so that a non-finite force is caught by the loop
instead of being clipped into a finite one.
"""

from __future__ import annotations

import math

from numba import njit


JIT = dict(cache=True, nogil=True, error_model="numpy")  # x / 0 gives inf or NaN, as numpy


@njit(**JIT)
def sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x  # 0.0 (or -0.0) and NaN, as numpy's sign


@njit(**JIT)
def clip(x, lo, hi):
    """``minimum(maximum(x, lo), hi)`` of numpy: NaN passes through."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(**JIT)
def maximum(a, b):
    """numpy's ``maximum``: NaN wins."""
    if a != a or a >= b:
        return a
    return b


@njit(**JIT)
def sincos(th, S, C):
    """``S = sin(th)``, ``C = cos(th)`` (libm's, as :mod:`math` and numpy's)."""
    for i in range(th.shape[0]):
        S[i] = math.sin(th[i])
        C[i] = math.cos(th[i])


@njit(**JIT)
def state_ok(y, v, th, w, th_lim, rail):
    """True when every trial is finite with ``|theta| <= th_lim`` and ``|y| <= rail``."""
    for i in range(y.shape[0]):
        if not (math.isfinite(y[i] + v[i] + th[i] + w[i]) and abs(th[i]) <= th_lim and abs(y[i]) <= rail):
            return False
    return True


@njit(**JIT)
def all_finite(u):
    for i in range(u.shape[0]):
        if not math.isfinite(u[i]):
            return False
    return True
