"""The cart-pendulum of the paper as a member of the family (:mod:`nnsmc.systems`).

The model itself is :mod:`nnsmc.model` (eq. 1-3, corrected); this module states it
in the family's interface: coordinates, parameters, constants of the compiled
dynamics, and how its parameters enter the MJCF twin ``models/cartpole.xml``.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from ..model import CartPoleParams, PlantConstants, energy as _energy, linearise as _linearise
from ..model import mass_matrix as _mass_matrix
from ..params import PLANT_PARAMS
from .base import twin_parts

NAME = "cartpole"
SUMMARY = "cart-pendulum of the paper: a cart on a rail driven by a force, a passive pendulum balanced upright"
COORDINATES = (("y", "m"), ("y_dot", "m/s"), ("theta", "rad"), ("theta_dot", "rad/s"))
INPUT = ("u", "N")
PARAMS = PLANT_PARAMS
MASS_NAMES = ("M", "m", "J")
U_MAX = None  # the paper gives no actuator limit (the MJCF's motor has no ctrlrange)
QPOS = (0, 1)
MODEL_FILE = "cartpole.xml"
NATIVE_DESIGNS = True  # the controllers' own designs (default, paper, tuned) are written for it
OWN_IDENTIFICATION = True  # an MJCF of it is identified by nnsmc.plants.identify (its Identification record)
SINE_AMPLITUDE = 5.0  # [N] the paper's open-loop sine (section 6)
NOMINAL_NAME = "paper"  # what its nominal parameters are called in reports (the paper's M, m, L)
# the cross-check's dynamics cases beyond the nominal and x1.2 masses: a pole with its own inertia
CHECK_PARAMS = {"distributed pole (J=0.01, l=0.2)": {"J": 0.01, "l": 0.2}}
Params = CartPoleParams
POINT_INERTIA = 1e-12  # MuJoCo rejects a body with exactly zero inertia (relative error 6e-12 in m L^2)


def constants(p: CartPoleParams) -> tuple[float, float, float, float, float]:
    """``(m l, I, (M+m) I, (m l)^2 g, (M+m) m l g)``: the products :func:`nnsmc.kernels.terms_sc` takes."""
    return PlantConstants.of(p).row()


def mass_matrix(p: CartPoleParams, x: Sequence[float]) -> np.ndarray:
    """``M(q)`` of eq. 1 in the order ``(y, theta)``."""
    return np.array(_mass_matrix(p, float(x[2])))


def energy(p: CartPoleParams, x: Sequence[float]) -> float:
    return _energy(p, tuple(float(v) for v in x))  # type: ignore[arg-type]


def linearise(p: CartPoleParams) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` at upright in closed form (:func:`nnsmc.model.linearise`)."""
    A, B = _linearise(p)
    return np.array(A, dtype=float), np.array(B, dtype=float)


def singular_angles(alpha1: float, alpha2: float, p: CartPoleParams) -> list[float]:
    """Angles θ in (-π, π] where ``alpha1 b1 + alpha2 b2 = 0`` (the law is singular).

    ``alpha1 b1 + alpha2 b2 = (alpha1 I - alpha2 m l cos θ) / D`` with ``I`` the
    hinge inertia, so it vanishes where ``cos θ = alpha1 I / (alpha2 m l)``.
    """
    ml = p.m * p.lc
    if alpha2 == 0.0:
        return [] if alpha1 != 0.0 else [float("nan")]
    den = alpha2 * ml
    if den != 0.0 and math.isfinite(den):
        ratio = alpha1 * p.hinge_inertia / den
    elif alpha1 == 0.0:
        ratio = 0.0
    else:  # alpha2 m l under- or overflowed (alpha2 = 1e-320, m = 1e-12): the quotients one at a time
        ratio = (alpha1 / alpha2) * (p.hinge_inertia / ml) if ml != 0.0 else math.inf
        ratio = 0.0 if math.isnan(ratio) else ratio
    if abs(ratio) > 1.0:
        return []
    th = math.acos(ratio)
    return [0.0] if th == 0.0 else sorted({-th, th})


def pole_length(p: CartPoleParams) -> float:
    """Hinge to bob [m]: what the camera ``wide`` frames in closed form (nnsmc.report.video.camera.run_extent)."""
    return p.L


def push_constants(p: CartPoleParams) -> tuple[float, float]:
    """``(M + m, L)``: the push's lever on the bob (:func:`nnsmc.kernels.rk4_step`)."""
    return p.M + p.m, p.L


def apply_params(spec: Any, p: CartPoleParams) -> None:
    """Write ``p`` into the parsed twin (bodies ``cart``, ``pole``, geoms ``rod``, ``bob``)."""
    cart, pole, rod, bob = twin_parts(spec, "the MJCF twin", ("cart", "pole"), ("rod", "bob"))
    cart.mass = p.M
    pole.mass = p.m
    pole.ipos = [0.0, 0.0, p.lc]
    inertia = p.J if p.J > 0 else POINT_INERTIA
    pole.inertia = [inertia, inertia, inertia]
    rod.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, p.L]
    bob.pos = [0.0, 0.0, p.L]
    spec.option.gravity = [0.0, 0.0, -p.g]

