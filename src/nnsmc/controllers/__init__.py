"""Controllers: the built-in ones, registered by name (:mod:`.registry`); plugins add theirs."""

from __future__ import annotations

from .base import Controller
from .iansmc import IANSMC
from .lqr import LQR
from .nnsmc_ctrl import NNSMC
from .openloop import NoForce, Sine
from .registry import REGISTRY, all_controllers, controller_class, register, register_builtin
from .smc import HierarchicalSMC, SaturatedSMC
from .stsmc import SuperTwistingSMC
from .swingup import SwingUp

register_builtin(NoForce, Sine, HierarchicalSMC, SaturatedSMC, IANSMC, NNSMC, LQR, SuperTwistingSMC, SwingUp)

__all__ = ["Controller", "REGISTRY", "all_controllers", "controller_class", "register"]
