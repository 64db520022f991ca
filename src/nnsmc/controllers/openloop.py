"""Open-loop validation inputs: no force, and a sine force."""

from __future__ import annotations

from .. import kernels
from ..params import Param
from .base import Controller


class NoForce(Controller):
    """``u = 0``: the passive cart-pendulum (free fall from the start)."""

    name = "none"
    summary = "u = 0 (open loop, validation)"
    stabilising = False

    def law_spec(self) -> tuple:
        return (kernels.LAW_NONE, kernels.law_params(kernels.LAW_NONE))


class Sine(Controller):
    """``u = amplitude · sin(omega · t)``."""

    name = "sine"
    summary = "u = amplitude sin(omega t) (open loop, validation)"
    stabilising = False
    PARAMS = {
        "amplitude": Param(5.0, "chosen", "force amplitude [N]"),
        "omega": Param(2.0, "chosen", "angular frequency [rad/s]"),
    }

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.amplitude = float(self.p["amplitude"])
        self.omega = float(self.p["omega"])

    def law_spec(self) -> tuple:
        return (kernels.LAW_SINE, kernels.law_params(kernels.LAW_SINE, amplitude=self.amplitude, omega=self.omega))
