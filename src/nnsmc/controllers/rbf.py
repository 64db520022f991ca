"""Gaussian radial-basis-function networks (eq. 15 and 19).

``phi_j(z) = exp(-|z - m_j|² / sigma_j²)`` and output ``W·phi(z)``; the networks
themselves are computed by the compiled laws (:mod:`nnsmc.kernels`).  The
gradients with respect to the centres and widths are the ones eq. 24-25 use:

    d phi_j / d m_j     = phi_j · 2 (z - m_j) / sigma_j²
    d phi_j / d sigma_j = phi_j · 2 |z - m_j|² / sigma_j³
"""

from __future__ import annotations

import itertools

import numpy as np


def basis_scalar(s: float, centres: np.ndarray, widths: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For a scalar input: ``phi``, ``d phi_j / d m_j`` and ``d phi_j / d sigma_j`` (each (k,)).

    The compiled :func:`nnsmc.kernels.rbf_scalar` that IANSMC's law calls, for one input.
    """
    from .. import kernels

    k = len(centres)
    phi, dm, ds = np.empty(k), np.empty(k), np.empty(k)
    kernels.rbf_scalar(float(s), np.ascontiguousarray(centres, dtype=float), np.ascontiguousarray(widths, dtype=float),
                       phi, dm, ds)
    return phi, dm, ds


def grid_centres(spans: tuple[float, ...], per_dim: int) -> np.ndarray:
    """Centres on a regular grid over ``[-span_i, span_i]`` in each dimension, (per_dim**d, d)."""
    axes = [np.linspace(-s, s, per_dim) if per_dim > 1 else np.zeros(1) for s in spans]
    return np.array(list(itertools.product(*axes)), dtype=float)
