"""Versions of the software a result was produced with."""

from __future__ import annotations

import platform

VERSION = "0.1.0"  # nnsmc's (pyproject.toml says the same; ``nnsmc.__version__``)


def versions() -> dict[str, str]:
    import mujoco
    import numpy

    return {"nnsmc": VERSION, "mujoco": mujoco.__version__, "numpy": numpy.__version__,
            "python": platform.python_version()}
