"""Exception classes.  They subclass built-ins so callers can catch either.

The CLI maps :class:`InputError` to exit status 2 (bad input, nothing run) and
:class:`RunFailed` to exit status 1 (the work started and could not finish).
"""

from __future__ import annotations


class NnsmcError(Exception):
    """Base class of every error nnsmc raises on purpose."""


class InputError(NnsmcError, ValueError):
    """A parameter, name, file or option that is not acceptable."""


class ModelError(InputError):
    """An MJCF model that cannot be loaded or is not a cart-pole."""


class RunFailed(NnsmcError, RuntimeError):
    """A command that started but could not produce its results."""


class RenderError(RunFailed):
    """No OpenGL backend, no ffmpeg, or a renderer that failed."""
