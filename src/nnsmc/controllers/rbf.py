"""Gaussian radial-basis-function networks (eq. 15 and 19).

``phi_j(z) = exp(-|z - m_j|² / sigma_j²)`` and output ``W·phi(z)``.  The
gradients with respect to the centres and widths are the ones eq. 24-25 use:

    d phi_j / d m_j     = phi_j · 2 (z - m_j) / sigma_j²
    d phi_j / d sigma_j = phi_j · 2 |z - m_j|² / sigma_j³
"""

from __future__ import annotations

import itertools

import numpy as np


def basis(z: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Activations ``phi`` (k,) for input ``z`` (d,), centres (k, d), widths (k,)."""
    diff = z[None, :] - centres
    return np.exp(-np.einsum("kd,kd->k", diff, diff) / widths**2)


def basis_scalar(s: float, centres: np.ndarray, widths: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For a scalar input: ``phi``, ``d phi_j / d m_j`` and ``d phi_j / d sigma_j`` (each (k,))."""
    diff = s - centres
    w2 = widths * widths
    phi = np.exp(-diff * diff / w2)
    dphi_dm = phi * 2.0 * diff / w2
    dphi_dsigma = phi * 2.0 * diff * diff / (w2 * widths)
    return phi, dphi_dm, dphi_dsigma


def grid_centres(spans: tuple[float, ...], per_dim: int) -> np.ndarray:
    """Centres on a regular grid over ``[-span_i, span_i]`` in each dimension, (per_dim**d, d)."""
    axes = [np.linspace(-s, s, per_dim) if per_dim > 1 else np.zeros(1) for s in spans]
    return np.array(list(itertools.product(*axes)), dtype=float)
