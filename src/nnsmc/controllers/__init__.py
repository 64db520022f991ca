"""Controller registry: name -> class."""

from __future__ import annotations

from ..errors import InputError
from .base import Controller
from .openloop import NoForce, Sine
from .iansmc import IANSMC
from .lqr import LQR
from .nnsmc_ctrl import NNSMC
from .smc import HierarchicalSMC, SaturatedSMC
from .stsmc import SuperTwistingSMC
from .swingup import SwingUp

REGISTRY: dict[str, type[Controller]] = {
    cls.name: cls for cls in (NoForce, Sine, HierarchicalSMC, SaturatedSMC, IANSMC, NNSMC, LQR, SuperTwistingSMC, SwingUp)
}


def register(cls: type[Controller]) -> type[Controller]:
    """Add a controller class to the registry (usable as a decorator)."""
    REGISTRY[cls.name] = cls
    return cls


def controller_class(name: str) -> type[Controller]:
    """The controller class called ``name``."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise InputError(f"unknown controller {name!r}; known: {', '.join(sorted(REGISTRY))}") from None


__all__ = ["Controller", "REGISTRY", "controller_class", "register"]
