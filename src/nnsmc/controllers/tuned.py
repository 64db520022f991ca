"""What a controller may tune (:class:`Tunable`) and its packaged ``tuned`` design.

The declarations a controller module reads at import; the procedure that finds the values,
which runs controllers, is :mod:`nnsmc.tuning` (a layer above the controllers).
"""

from __future__ import annotations

import copy
import functools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PACKAGED = Path(__file__).resolve().parent / "tuned.toml"


@dataclass(frozen=True)
class Tunable:
    """A tunable parameter's search range; ``log``: searched on a log scale."""

    low: float
    high: float
    log: bool = False
    integer: bool = False  # rounded to the nearest integer (a node count)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"tunable range [{self.low}, {self.high}] is empty or not finite")
        if self.log and self.low <= 0:
            raise ValueError(f"log-scaled range [{self.low}, {self.high}] must be positive")

    def value(self, unit: float) -> float:
        """The parameter at ``unit`` in [0, 1] of the range."""
        if self.log:
            v = math.exp(math.log(self.low) + unit * (math.log(self.high) - math.log(self.low)))
        else:
            v = self.low + unit * (self.high - self.low)
        return float(round(v)) if self.integer else float(v)

    def text(self, v: float) -> str:
        """``v`` as a ``--set`` value."""
        return str(int(v)) if self.integer else repr(float(v))


@functools.lru_cache(maxsize=4)
def _load(path: Path) -> dict[str, dict[str, Any]]:
    if not path.is_file():
        return {}
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def packaged(path: Path = PACKAGED) -> dict[str, dict[str, Any]]:
    """The packaged tuned values, controller -> table (empty when the file is absent); a copy."""
    return copy.deepcopy(_load(path))


def tuned_design(controller: str, base: dict[str, tuple[Any, str]], fair: dict[str, tuple[Any, str]]) -> dict[str, tuple[Any, str]] | None:
    """The ``tuned`` design of ``controller``: ``base``, its FAIR values, and the packaged tuned values (source ``tuned``)."""
    table = packaged().get(controller)
    if table is None:
        return None
    values = {k: (v, "tuned") for k, v in table.items() if k != "procedure"}
    return {**base, **fair, **values}
