"""Users' own controllers: modules that register them, loaded by name or by file.

Three ways to name a plugin, all of them loaded before a command looks a
controller up:

* ``--plugin MODULE_OR_FILE.py`` on any command that takes ``--controller``
  (repeatable);
* the ``NNSMC_PLUGINS`` environment variable: entries separated by
  ``os.pathsep`` (``:`` on Linux);
* an installed package's entry point in the group ``nnsmc.controllers``
  (``[project.entry-points."nnsmc.controllers"] mine = "mypkg.controllers"``).

A plugin is a Python module that calls :func:`nnsmc.controllers.register`
(or :func:`nnsmc.laws.compiled_law`) when it is imported.  A file is imported
under a name derived from its absolute path, so loading it twice imports it
once.  ``--plugin`` entries are also added to ``NNSMC_PLUGINS`` of this
process, so worker processes (the sweep's, the reproduction's) load them too;
a Dask worker on another machine needs the module importable there, which an
entry point of an installed package gives.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Iterable

from .controllers import registry
from .errors import InputError

ENV = "NNSMC_PLUGINS"
ENTRY_POINT_GROUP = "nnsmc.controllers"

_loaded: dict[str, ModuleType] = {}  # spec as given -> module


def _is_file(spec: str) -> bool:
    return spec.endswith(".py") or os.sep in spec or (os.altsep is not None and os.altsep in spec)


def _import_file(path: Path) -> ModuleType:
    resolved = path.resolve()
    if not resolved.is_file():
        raise InputError(f"plugin {str(path)!r} not found (give a .py file or an importable module name)")
    digest = hashlib.sha1(str(resolved).encode()).hexdigest()[:12]
    name = f"nnsmc_plugin_{''.join(ch if ch.isalnum() else '_' for ch in resolved.stem)}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, resolved)
    if spec is None or spec.loader is None:
        raise InputError(f"plugin {str(path)!r} cannot be imported (not a Python source file)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # before exec: numba and pickle find functions by module name
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def load(spec: str) -> ModuleType:
    """Import the plugin ``spec`` (a ``.py`` file or a module name) once; its registrations take effect.

    Raises
    ------
    InputError
        The file or module does not exist, or importing it failed (the message
        names the plugin and the error, on one line).
    """
    spec = str(spec).strip()
    if not spec:
        raise InputError("plugin name is empty")
    if spec in _loaded:
        return _loaded[spec]
    try:
        if _is_file(spec):
            module = _import_file(Path(spec))
        else:
            try:
                module = importlib.import_module(spec)
            except ModuleNotFoundError as exc:
                if exc.name != spec.split(".")[0] and exc.name != spec:
                    raise
                raise InputError(f"plugin {spec!r} not found: no module of that name (or give a path to a .py file)"
                                 ) from None
    except InputError:
        raise
    except Exception as exc:  # the plugin's own bug: one line that names it
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise InputError(f"plugin {spec!r} failed to import: {type(exc).__name__}: {first}") from exc
    _loaded[spec] = module
    return module


def _env_entries() -> list[str]:
    return [e for e in os.environ.get(ENV, "").split(os.pathsep) if e.strip()]


def _entry_points() -> list:
    from importlib.metadata import entry_points

    return list(entry_points(group=ENTRY_POINT_GROUP))


def load_configured() -> list[str]:
    """Load every plugin named by ``NNSMC_PLUGINS`` and by the ``nnsmc.controllers`` entry points."""
    names = []
    for spec in _env_entries():
        load(spec)
        names.append(spec)
    for ep in _entry_points():
        key = f"entry point {ep.name} = {ep.value}"
        if key in _loaded:
            continue
        try:
            _loaded[key] = ep.load()
        except Exception as exc:
            raise InputError(f"plugin {key!r} (group {ENTRY_POINT_GROUP}) failed to import: "
                             f"{type(exc).__name__}: {exc}") from exc
        names.append(key)
    return names


def use(specs: Iterable[str]) -> None:
    """Load ``specs`` (``--plugin``) and add them to this process's ``NNSMC_PLUGINS`` for its workers.

    Files are recorded by absolute path, so a worker started in another directory finds them.
    """
    entries = _env_entries()
    for spec in specs:
        load(spec)
        entry = str(Path(spec).resolve()) if _is_file(spec) else spec
        if entry not in entries:
            entries.append(entry)
    if entries:
        os.environ[ENV] = os.pathsep.join(entries)


def configured() -> list[str]:
    """The entries of this process's ``NNSMC_PLUGINS`` (after :func:`use`: the ``--plugin`` ones too)."""
    return _env_entries()


def loaded() -> list[str]:
    """The plugins loaded in this process, as given."""
    return list(_loaded)


# a controller name not registered yet: load the configured plugins, then look again
registry.ON_MISS.append(load_configured)
