"""mediapy finds an ffmpeg program after ``import nnsmc``, with no set-up by hand.

mediapy looks for a program called ``ffmpeg`` on ``PATH`` unless told otherwise
(``mediapy.set_ffmpeg``); the ffmpeg that imageio-ffmpeg bundles has another
name in another directory, so ``mediapy.read_video`` of an nnsmc video failed
with "Program 'ffmpeg' is not found" on a machine without a system ffmpeg.

:func:`install` (called by ``import nnsmc``) does not import mediapy, which
costs time: it adds a finder to ``sys.meta_path`` that, the first time mediapy
is imported, lets the import finish and then calls :func:`configure`; if mediapy
is already imported, it configures it at once.  :func:`configure` changes
nothing when mediapy already finds a program (an ffmpeg on ``PATH``, or the
user's own ``set_ffmpeg``), and otherwise points it at
:func:`nnsmc.report.video.find_ffmpeg`'s program (the one nnsmc writes videos with).
"""

from __future__ import annotations

import sys
from types import ModuleType
from typing import Any, Sequence


def configure(mediapy: ModuleType) -> bool:
    """Point ``mediapy`` at nnsmc's ffmpeg unless it finds one itself; whether it finds one now."""
    try:
        if mediapy.video_is_available():
            return True
        from ...errors import RenderError
        from .files import find_ffmpeg

        try:
            mediapy.set_ffmpeg(find_ffmpeg())
        except RenderError:  # no ffmpeg anywhere: mediapy's own error says so when it is used
            return False
        return bool(mediapy.video_is_available())
    except Exception:  # a mediapy without these functions: leave it as it is
        return False


class _ConfiguringLoader:  # duck-typed (importlib.abc costs import time)
    """Runs mediapy's own loader, then :func:`configure` on the new module."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def create_module(self, spec: Any) -> ModuleType | None:
        return self._inner.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._inner.exec_module(module)
        configure(module)

    def __getattr__(self, name: str) -> Any:  # get_source, get_filename, ... of the real loader
        return getattr(self._inner, name)


class _MediapyFinder:
    """Finds mediapy through the other finders and wraps its loader (once)."""

    def find_spec(self, name: str, path: Sequence[str] | None = None, target: ModuleType | None = None
                  ) -> Any:
        if name != "mediapy":
            return None
        import importlib.util  # here: it is not imported yet at ``import nnsmc``

        uninstall()  # one import only; and find_spec below must not come back here
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _ConfiguringLoader(spec.loader)
        return spec


_FINDER = _MediapyFinder()


def install() -> None:
    """Configure mediapy now if it is imported, else when it is (see the module docstring)."""
    if "mediapy" in sys.modules:
        configure(sys.modules["mediapy"])
    elif _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)


def uninstall() -> None:
    """Remove the finder (if mediapy has not been imported since :func:`install`)."""
    while _FINDER in sys.meta_path:
        sys.meta_path.remove(_FINDER)
