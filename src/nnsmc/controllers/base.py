"""What a controller is.

A controller is built from its resolved parameters, the *nominal* plant (never
the true one), the time step and the target.  Each step the runner calls it
with the time and the measured state; it returns the force to hold over the
step and keeps its internal state (adaptive weights, ...) to itself.  Its
internal signals, named by ``signal_names``, are read from ``signals`` after
each call and become extra columns of ``trajectory.csv``.
"""

from __future__ import annotations

from typing import Any, ClassVar

from ..model import CartPoleParams, State
from ..params import Param


class Controller:
    """Base class.  Subclasses set ``name``, ``PARAMS`` and implement ``__call__``.

    Parameters
    ----------
    params : dict
        Resolved values of every name in ``PARAMS``.
    nominal : CartPoleParams
        The controller's model of the plant.
    dt : float
        Control period [s] (equal to the plant step).
    yd : float
        Target cart position [m].
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    PARAMS: ClassVar[dict[str, Param]] = {}
    # Named designs: design name -> {param: (value, source)} replacing defaults.
    DESIGNS: ClassVar[dict[str, dict[str, tuple[Any, str]]]] = {}
    # Stabilising controllers are held to the |theta| limit; open-loop ones are not.
    stabilising: ClassVar[bool] = True
    # Controllers this one is built with: constructor keyword -> the str parameter naming it.
    # nnsmc.runner.make_controller builds each (its default design, the same nominal plant,
    # period and target) and passes it in, so a controller never resolves a configuration.
    INJECTED: ClassVar[dict[str, str]] = {}
    signal_names: tuple[str, ...] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # Every float parameter of a controller with a sign rule is a gain: --force may flip it.
        from dataclasses import replace

        cls.PARAMS = {k: (replace(v, gain=True) if v.kind == "float" and v.check in ("positive", "negative") else v)
                      for k, v in cls.PARAMS.items()}

    def __init__(self, params: dict[str, Any], nominal: CartPoleParams, dt: float, yd: float) -> None:
        self.p = dict(params)
        self.nominal = nominal
        self.dt = float(dt)
        self.yd = float(yd)
        self.signals: tuple[float, ...] = tuple(0.0 for _ in self.signal_names)

    def reset(self) -> None:
        """Return to the initial internal state (called by the runner before a run)."""

    def __call__(self, t: float, x: State) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def surface(self) -> dict[str, float] | None:
        """``{c1, c2, alpha1, alpha2}`` for sliding-mode controllers, else ``None``."""
        return None
