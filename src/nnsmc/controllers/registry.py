"""The controller registry: name -> class, for the built-in controllers and the plugins'.

A name that is not registered yet is looked up once more after the loaders in
:data:`ON_MISS` have run (:mod:`nnsmc.plugins` adds the one that loads the
``NNSMC_PLUGINS`` modules and the ``nnsmc.controllers`` entry points), so a
worker process finds a plugin's controller by name as the parent did.
"""

from __future__ import annotations

from typing import Callable

from ..errors import InputError
from ..params import Param
from .base import Controller

REGISTRY: dict[str, type[Controller]] = {}
BUILTIN: set[str] = set()
# called, in order, before an unknown name is refused (each at most once per process)
ON_MISS: list[Callable[[], None]] = []
_ran: set[int] = set()


def _check(cls: type) -> None:
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise InputError(f"register({cls!r}): a controller must subclass nnsmc.controllers.Controller")
    name = getattr(cls, "name", "")
    if not isinstance(name, str) or not name.strip() or any(ch.isspace() or ch in ",=" for ch in name):
        raise InputError(f"register({cls.__name__}): its name {name!r} must be a non-empty word "
                         f"(no spaces, commas or '=')")
    params = getattr(cls, "PARAMS", {})
    if not isinstance(params, dict) or not all(isinstance(k, str) and isinstance(v, Param) for k, v in params.items()):
        raise InputError(f"register({cls.__name__}): PARAMS must map names to nnsmc.params.Param")


def register(cls: type[Controller]) -> type[Controller]:
    """Add a controller class to the registry (usable as a decorator).

    A name already taken by another class is refused (a plugin cannot replace a
    built-in controller, nor another plugin's, by accident); registering the same
    class again does nothing.
    """
    _check(cls)
    old = REGISTRY.get(cls.name)
    if old is not None and old is not cls:
        where = "a built-in controller" if cls.name in BUILTIN else f"{old.__module__}.{old.__qualname__}"
        raise InputError(f"cannot register {cls.__module__}.{cls.__qualname__} as {cls.name!r}: "
                         f"that name is {where}")
    REGISTRY[cls.name] = cls
    return cls


def register_builtin(*classes: type[Controller]) -> None:
    for cls in classes:
        register(cls)
        BUILTIN.add(cls.name)


def controller_class(name: str) -> type[Controller]:
    """The controller class called ``name``."""
    if name not in REGISTRY:
        for load in ON_MISS:
            if id(load) not in _ran:
                _ran.add(id(load))
                load()
    try:
        return REGISTRY[name]
    except KeyError:
        raise InputError(f"unknown controller {name!r}; known: {', '.join(sorted(REGISTRY))} "
                         f"(a plugin's controllers: --plugin FILE.py or NNSMC_PLUGINS)") from None


def all_controllers() -> dict[str, type[Controller]]:
    """Every registered controller, after the configured plugins have been loaded."""
    for load in ON_MISS:
        if id(load) not in _ran:
            _ran.add(id(load))
            load()
    return dict(sorted(REGISTRY.items()))
