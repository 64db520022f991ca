"""Choosing MuJoCo's OpenGL backend for headless rendering.

MuJoCo reads ``MUJOCO_GL`` once, when ``import mujoco`` runs, and PyOpenGL reads
``PYOPENGL_PLATFORM`` when it is first imported.  The backend must
therefore be chosen before anything imports either: ``nnsmc.cli.main`` calls
:func:`select_backend` before running a command that renders, and nothing the
CLI imports at start-up imports mujoco (the plant imports it lazily).

The rules, in order:

1. ``--gl osmesa`` / ``--gl egl`` (``requested``) wins; its library must exist.
2. Otherwise a ``MUJOCO_GL`` the user already set is respected as it is
   (``PYOPENGL_PLATFORM`` too).
3. Otherwise OSMesa (software, works on any machine with ``libosmesa6``);
   EGL if libOSMesa is missing (one line on stderr says so); a
   :class:`~nnsmc.errors.RenderError` naming both Debian packages if neither
   library can be loaded.

When mujoco is already imported (a Python session, a test process) the choice
can no longer change *this* process; :func:`in_process_ok` says whether the
backend it was imported with is the chosen one, and :mod:`nnsmc.report.video`
renders in spawned worker processes (which import mujoco afresh with the
environment set here) when it is not.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

from ..errors import InputError, RenderError

BACKENDS = ("osmesa", "egl")
# Sonames tried first (fast), then ctypes.util.find_library(FIND_NAME) as PyOpenGL does.
LIBRARIES = {"osmesa": ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"),
             "egl": ("libEGL.so.1", "libEGL.so")}
FIND_NAME = {"osmesa": "OSMesa", "egl": "EGL"}
DEBIAN_PACKAGE = {"osmesa": "libosmesa6", "egl": "libegl1"}
LIBRARY_NAME = {"osmesa": "libOSMesa", "egl": "libEGL"}

_notified = False


def library_available(backend: str) -> bool:
    """Whether the system library of ``backend`` ("osmesa" or "egl") can be loaded."""
    for name in LIBRARIES[backend]:
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            pass
    found = ctypes.util.find_library(FIND_NAME[backend])
    if found:
        try:
            ctypes.CDLL(found)
            return True
        except OSError:
            pass
    return False


def available_backends() -> tuple[str, ...]:
    """The headless backends whose library exists on this machine."""
    return tuple(b for b in BACKENDS if library_available(b))


def active_backend() -> str | None:
    """The backend the already imported mujoco uses, or ``None`` if mujoco is not imported.

    An empty ``MUJOCO_GL`` at import means GLFW (needs a display).  Returns
    ``"unknown"`` if mujoco is imported but its choice cannot be read.
    """
    if "mujoco" not in sys.modules:
        return None
    mod = sys.modules.get("mujoco.rendering.classic.gl_context")
    value = getattr(mod, "_MUJOCO_GL", None)  # mujoco 3.x-4.x keep the value they read here
    if value is None:
        return "unknown"
    return value or "glfw"


def _missing(backend: str) -> str:
    return f"{LIBRARY_NAME[backend]} not found (Debian package {DEBIAN_PACKAGE[backend]})"


def choose_backend(requested: str | None = None) -> str:
    """The backend to use under the rules above, without changing anything."""
    if requested is not None and requested not in BACKENDS:
        raise InputError(f"unknown GL backend {requested!r}; known: {', '.join(BACKENDS)}")
    if requested is not None:
        if not library_available(requested):
            other = "egl" if requested == "osmesa" else "osmesa"
            raise RenderError(f"--gl {requested}: {_missing(requested)}; install it or use --gl {other}")
        return requested
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    if user:
        return user
    if library_available("osmesa"):
        return "osmesa"
    if library_available("egl"):
        global _notified
        if not _notified:
            print(f"nnsmc: {_missing('osmesa')}; rendering with EGL", file=sys.stderr)
            _notified = True
        return "egl"
    raise RenderError("no OpenGL library for headless rendering: libOSMesa and libEGL are both missing; "
                      "install the Debian package libosmesa6 (or libegl1)")


def select_backend(requested: str | None = None) -> str:
    """Choose the backend and set ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` for it.

    Call before anything imports mujoco.  Returns the backend that mujoco will
    use when imported from now on, here or in a spawned child process.  A
    ``MUJOCO_GL`` set by the user (and no ``requested``) is left untouched.
    """
    chosen = choose_backend(requested)
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested is not None or not user:
        os.environ["MUJOCO_GL"] = chosen
        os.environ["PYOPENGL_PLATFORM"] = chosen
    return chosen


def in_process_ok(chosen: str) -> bool:
    """Whether this process can render with ``chosen`` (mujoco not yet imported, or imported with it)."""
    active = active_backend()
    return active is None or active == chosen
