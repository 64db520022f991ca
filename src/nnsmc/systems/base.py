"""What the family's systems share: validation of their parameter records by their declarations, the mass
factor, the dict, and the lookup of the parts of a parsed MJCF twin (:func:`twin_parts`).

A system's ``Params`` is a frozen dataclass whose fields are its ``PARAMS`` (each a
:class:`nnsmc.params.Param`); it inherits :class:`DeclaredParams` and names, as keywords, its
declarations and the fields a mass error scales (``class Params(DeclaredParams, declared=PARAMS,
scaled=MASS_NAMES)``, kept as ``_DECLARED`` and ``_SCALED``).  Its fields and their documentation
are made from the declarations (one float each, its default the declared one, in their order):
a parameter is named once.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import fields, replace
from typing import Any, Sequence

from ..errors import InputError, ModelError

TINY = 2.2250738585072014e-308  # smallest normal float: a product below it has underflowed


def is_number(value: object) -> bool:
    """A real number (``bool`` is not one)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class DeclaredParams:
    """Methods of a system's frozen parameter dataclass (module docstring)."""

    _DECLARED: dict[str, Any] = {}
    _SCALED: tuple[str, ...] = ()

    def __init_subclass__(cls, declared: dict[str, Any] | None = None, scaled: tuple[str, ...] = (),
                          **kwargs: Any) -> None:
        """``class Params(DeclaredParams, declared=PARAMS, scaled=MASS_NAMES)``: one float field per
        declaration, its default the declared one, in their order (made before ``@dataclass`` reads
        the class), and a numpydoc ``Parameters`` section from the declarations' texts."""
        super().__init_subclass__(**kwargs)
        if declared is None:
            return  # a subclass of a system's record (the pendubot's of the two-link one) keeps its fields
        if inspect.get_annotations(cls):
            raise TypeError(f"{cls.__name__}: its fields are its declarations; annotate none in the class body")
        odd = [name for name, d in declared.items() if d.kind != "float" or d.optional or name in cls.__dict__]
        if odd:
            raise TypeError(f"{cls.__name__}: a declared field is a required float not defined in the class body; "
                            f"not so: {', '.join(odd)}")
        cls._DECLARED, cls._SCALED = declared, tuple(scaled)
        cls.__annotations__ = {name: "float" for name in declared}
        for name, decl in declared.items():
            setattr(cls, name, decl.default)
        entries = [f"    {name} : float\n        {decl.doc} (default {decl.default!r}, {decl.source}; {decl.check})"
                   for name, decl in declared.items()]
        cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n\n    Parameters\n    ----------\n" + "\n".join(entries) + "\n"

    def __post_init__(self) -> None:
        self.check_declared()
        self.check_steppable()

    def check_steppable(self) -> None:
        """Refuse, in one line, values whose constants floating point cannot step: each system's own
        rule, beside its closed form (none here)."""

    def check_declared(self) -> None:
        """Every field a number within its declaration (:meth:`nnsmc.params.Param.validate`), else one line."""
        for name, decl in self._DECLARED.items():
            value = getattr(self, name)
            if not is_number(value):
                raise InputError(f"{name} = {value!r} is not allowed: it must be a number")
            decl.validate(name, value)

    def shown(self) -> str:
        """``name = value, ...`` of every field, for messages."""
        return ", ".join(f"{f.name} = {getattr(self, f.name):g}" for f in fields(self))  # type: ignore[arg-type]

    def scaled(self, mass_scale: float) -> Any:
        """The same system with the fields a mass error scales (``_SCALED``) times ``mass_scale``."""
        if not (is_number(mass_scale) and math.isfinite(mass_scale) and mass_scale > 0):
            raise InputError(f"mass_scale = {mass_scale!r} is not allowed: it must be a finite number > 0")
        return replace(self, **{name: getattr(self, name) * mass_scale for name in self._SCALED})  # type: ignore[type-var]

    def as_dict(self) -> dict[str, float]:
        """Every parameter by name, as floats."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]


def twin_parts(spec: Any, what: str, bodies: Sequence[str], geoms: Sequence[str]) -> tuple[Any, ...]:
    """The bodies ``bodies``, then the geoms ``geoms``, of the parsed twin ``spec`` (an ``MjSpec``).

    A missing part is refused in one line (:class:`~nnsmc.errors.ModelError`) naming them all:
    ``"{what} must have bodies 'a', 'b' and geoms 'c', 'd'"``.
    """
    try:
        parts = tuple(spec.body(n) for n in bodies) + tuple(spec.geom(n) for n in geoms)
    except Exception:  # a spec that is not one: refused as a missing part
        parts = (None,)
    if any(part is None for part in parts):
        listed = lambda names: ", ".join(f"'{n}'" for n in names)  # noqa: E731
        raise ModelError(f"{what} must have bodies {listed(bodies)} and geoms {listed(geoms)}")
    return parts
