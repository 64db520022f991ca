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

import numpy as np

from .. import kernels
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
    # The systems (nnsmc.systems) this controller is written for; None: every system (it reads the
    # plant only through the nominal model's compiled terms).
    SYSTEMS: ClassVar[tuple[str, ...] | None] = None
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

    def __call__(self, t: float, x: State) -> float:
        """The force at ``(t, x)``: the compiled law of :meth:`law_spec` for one trial
        (:func:`nnsmc.kernels.law_one`, which reads the law's parameters by name), its signals kept.

        A controller with a law in Python overrides this method instead (and has no ``law_spec``).
        The law's arguments are built once and again only when a state array was replaced (``reset``)
        or :meth:`law_called` dropped them (a law whose constants change after its first call).
        """
        state = [getattr(self, name) for name in self.LAW_STATE]
        cached = self.__dict__.get("_law_cache")
        if cached is None or any(a is not b for a, b in zip(cached[0], state)):
            spec = self.law_spec()
            if spec is None:
                raise TypeError(f"controller {self.name!r} defines neither __call__ nor law_spec")
            cached = self._law_cache = (state, law_arguments(spec, state))
        sig = np.empty(len(self.signal_names))
        u = kernels.law_one(*cached[1], t, *x, sig)
        self.signals = tuple(sig.tolist())
        self.law_called()
        return self.limit.note(u) if self.limit is not None else u

    def surface(self) -> dict[str, float] | None:
        """``{c1, c2, alpha1, alpha2}`` for sliding-mode controllers, else ``None``."""
        return None

    # --- the compiled law (nnsmc.kernels.law, law_one) ------------------------------
    # Names of the law's state arrays (first axis = trial), in the order of fast()'s A.
    LAW_STATE: ClassVar[tuple[str, ...]] = ()
    # The force limit the law clips to, counted by after_fast as by each call (None: none).
    limit: Any = None

    @classmethod
    def has_compiled_law(cls) -> bool:
        """True when the class's law is its :meth:`law_spec`: defined with (or below) its ``__call__``.

        A subclass that overrides ``__call__`` but inherits ``law_spec`` has a new law, which
        the compiled loops must not replace by the inherited one.
        """
        def owner(name: str) -> type:
            return next(k for k in cls.__mro__ if name in k.__dict__)

        spec = owner("law_spec")
        return spec is not Controller and issubclass(spec, owner("__call__"))

    def law_spec(self) -> tuple | None:
        """``(kind, P, sc, pc, V1, V2, M2)``: the compiled law's kind and constants, or ``None``.

        ``None`` (the default) means the law is Python only; the runner then steps it in Python.
        """
        return None

    def fast(self) -> tuple | None:
        """``(kind, P, sc, pc, V1, V2, M2, A)`` of :func:`nnsmc.kernels.law_one` for this one
        trial (``A``: the ``LAW_STATE`` arrays, updated in place), or ``None`` while the law
        cannot run compiled."""
        spec = self.law_spec() if self.has_compiled_law() else None
        if spec is None:
            return None
        return law_arguments(spec, [getattr(self, name) for name in self.LAW_STATE])

    def law_called(self) -> None:
        """The compiled law has been called (in a compiled loop or a batch); nothing by default."""

    def after_fast(self, u_calls: Any, signals: tuple[float, ...]) -> None:
        """The compiled loop called the law with the forces ``u_calls``; ``signals`` are its last."""
        self.signals = signals
        if len(u_calls):
            self.law_called()
        if self.limit is not None:
            self.limit.note_all(u_calls)


_E1 = np.zeros(0)
_E2 = np.zeros((0, 0))


def law_arguments(spec: tuple, state: list) -> tuple:
    """``spec`` of :meth:`Controller.law_spec` with the state arrays ``A``: every law's argument
    types are the same (one compiled loop), so the unused slots are empty arrays."""
    kind, P, *arrays = (tuple(spec) + (None,) * 5)[:7]
    sc, pc, V1, V2, M2 = (e if a is None else a for a, e in zip(arrays, (_E1, _E1, _E1, _E1, _E2)))
    A = tuple(state) + (_E2,) * (4 - len(state))
    return (kind, np.asarray(P, dtype=float), sc, pc, V1, V2, M2, A)
