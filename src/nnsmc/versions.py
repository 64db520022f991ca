"""Versions of the software a result was produced with."""

from __future__ import annotations

import platform


def versions() -> dict[str, str]:
    import mujoco
    import numpy

    from . import __version__

    return {"nnsmc": __version__, "mujoco": mujoco.__version__, "numpy": numpy.__version__,
            "python": platform.python_version()}
