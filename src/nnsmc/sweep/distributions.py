"""Distributions of a sweep's randomised parameters, declared as data.

Each entry of a spec's ``[randomize]`` table is a TOML inline table such as
``M = { dist = "uniform", low = 16.0, high = 24.0 }`` or a bare number (the
parameter is then fixed for every run).  :func:`parse_dist` checks the table
once, when the spec is read; :meth:`Dist.draw` turns one ``numpy`` Generator
into one value; :meth:`Dist.support` is what the spec checks against the
parameter's allowed range (a mass must be > 0 over the whole support).

``grid`` entries are not drawn: the grid parameters together form a Cartesian
product and run ``index`` uses its point ``index mod size`` (see
:mod:`nnsmc.sweep.spec`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError

DIST_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # name: (required keys, optional keys)
    "uniform": (("low", "high"), ()),
    "loguniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("low", "high")),
    "choice": (("values",), ("weights",)),
    "grid": ((), ("values", "low", "high", "num")),
    "fixed": (("value",), ()),
}
DIST_NAMES = tuple(DIST_KEYS)


def _number(where: str, key: str, raw: Any) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise InputError(f"{where}: {key} = {raw!r} is not allowed: it must be a number")
    v = float(raw)
    if not math.isfinite(v):
        raise InputError(f"{where}: {key} = {raw!r} is not allowed: it must be finite")
    return v


def _numbers(where: str, key: str, raw: Any) -> tuple[float, ...]:
    if not isinstance(raw, (list, tuple)) or not raw:
        raise InputError(f"{where}: {key} = {raw!r} is not allowed: it must be a non-empty list of numbers")
    return tuple(_number(where, key, v) for v in raw)


GRID_INLINE = 1000  # a grid of at most this many points is written out in the manifest (its digest stays)


class Linspace:
    """``numpy.linspace(low, high, num)`` one value at a time: ``len`` and indexing, never expanded."""

    def __init__(self, low: float, high: float, num: float) -> None:
        self.low, self.high, self.num = float(low), float(high), int(num)
        self.step = (self.high - self.low) / (self.num - 1) if self.num > 1 else 0.0

    def __len__(self) -> int:
        return self.num

    def __getitem__(self, j: int) -> float:
        if not 0 <= j < self.num:
            raise IndexError(j)
        if j == self.num - 1 and self.num > 1:
            return self.high  # numpy sets the endpoint exactly
        return float(j * self.step + self.low)  # numpy's arithmetic: arange(num) * step + start


@dataclass(frozen=True)
class Dist:
    """One parameter's distribution.

    ``kind`` is one of :data:`DIST_NAMES`; ``args`` holds its numbers:
    uniform / loguniform ``(low, high)``; normal ``(mean, std, low, high)``
    with ``low``/``high`` ``-inf``/``inf`` when not truncated; choice the
    values then the normalised weights; grid the values; fixed ``(value,)``.
    """

    kind: str
    args: tuple[float, ...]
    n_values: int = 0  # choice: how many of args are values (the rest are weights); grid: -1 = symbolic
    # (a grid of more than GRID_INLINE points stays (low, high, num): it is never expanded)

    @property
    def random(self) -> bool:
        """True if the value is drawn (not fixed and not a grid)."""
        return self.kind not in ("fixed", "grid")

    @property
    def symbolic(self) -> bool:
        """A grid kept as ``(low, high, num)`` (:class:`Linspace` gives its values one at a time)."""
        return self.kind == "grid" and self.n_values == -1

    @property
    def values(self) -> Any:
        if self.kind == "choice":
            return self.args[: self.n_values]
        if self.symbolic:
            return Linspace(*self.args)
        if self.kind in ("grid", "fixed"):
            return self.args
        raise AttributeError(f"a {self.kind} distribution has no list of values")

    def support(self) -> tuple[float, float]:
        """Smallest and largest value the distribution can produce."""
        if self.kind in ("uniform", "loguniform"):
            return self.args[0], self.args[1]
        if self.kind == "normal":
            return self.args[2], self.args[3]
        if self.symbolic:
            return self.args[0], self.args[1]
        vals = self.values
        return min(vals), max(vals)

    def draw(self, rng: np.random.Generator) -> float:
        """One value from ``rng`` (not for ``grid``, whose value comes from the run index)."""
        k, a = self.kind, self.args
        if k == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if k == "loguniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        if k == "normal":
            mean, std, lo, hi = a
            if lo == -math.inf and hi == math.inf:
                return float(rng.normal(mean, std))
            return truncated_normal(mean, std, lo, hi, float(rng.random()))
        if k == "choice":
            vals = a[: self.n_values]
            weights = np.array(a[self.n_values:]) if len(a) > self.n_values else None
            return float(vals[int(rng.choice(len(vals), p=weights))])
        if k == "fixed":
            return a[0]
        raise ValueError(f"a {k} parameter is not drawn")

    def as_data(self) -> Any:
        """The canonical TOML/JSON form (what the manifest hashes)."""
        k, a = self.kind, self.args
        if k == "fixed":
            return a[0]
        if k in ("uniform", "loguniform"):
            return {"dist": k, "low": a[0], "high": a[1]}
        if k == "normal":
            out: dict[str, Any] = {"dist": k, "mean": a[0], "std": a[1]}
            if a[2] != -math.inf:
                out["low"] = a[2]
            if a[3] != math.inf:
                out["high"] = a[3]
            return out
        if k == "choice":
            out = {"dist": k, "values": list(a[: self.n_values])}
            if len(a) > self.n_values:
                out["weights"] = list(a[self.n_values:])
            return out
        if self.symbolic:
            return {"dist": k, "low": a[0], "high": a[1], "num": int(a[2])}
        return {"dist": k, "values": list(a)}

    def describe(self) -> str:
        """Short human form, e.g. ``U(16, 24)``."""
        k, a = self.kind, self.args
        if k == "uniform":
            return f"U({a[0]:g}, {a[1]:g})"
        if k == "loguniform":
            return f"logU({a[0]:g}, {a[1]:g})"
        if k == "normal":
            trunc = "" if (a[2], a[3]) == (-math.inf, math.inf) else f" on [{a[2]:g}, {a[3]:g}]"
            return f"N({a[0]:g}, {a[1]:g}²){trunc}"
        if k == "choice":
            return "one of {" + ", ".join(f"{v:g}" for v in self.values) + "}"
        if self.symbolic:
            return f"grid of {int(a[2])} from {a[0]:g} to {a[1]:g}"
        if k == "grid":
            return "grid {" + ", ".join(f"{v:g}" for v in a) + "}"
        return f"{a[0]:g}"


def truncated_normal(mean: float, std: float, lo: float, hi: float, u: float) -> float:
    """The value of the normal ``(mean, std)`` truncated to ``[lo, hi]`` at the quantile ``u`` in [0, 1).

    The inverse CDF of one uniform draw, no rejection loop.  An interval entirely above the
    mean is mirrored below it, where the CDF keeps its relative precision (above the mean
    ``Phi`` rounds to 1: ``[9, 10]`` standard deviations gave 10 for every draw); one so far
    out that even the mirrored CDF underflows (beyond ~37 standard deviations) goes to
    scipy's ``truncnorm`` (log-space, ~3 ms a draw).  Intervals that reach the mean draw as
    they always did (the same bits for the same seed).
    """
    from scipy.special import ndtr, ndtri

    a, b = (lo - mean) / std, (hi - mean) / std
    flip = a > 0.0
    if flip:
        a, b = -b, -a
    p_lo, p_hi = float(ndtr(a)), float(ndtr(b))
    # numpy's uniform(p_lo, p_hi), the same arithmetic; nearly underflowed CDFs go to log space
    z = float(ndtri(p_lo + (p_hi - p_lo) * u)) if p_hi > p_lo and p_hi > 1e-300 else math.nan
    if not a <= z <= b:  # the CDF underflowed: log-space
        from scipy.stats import truncnorm

        z = float(truncnorm.ppf(u, a, b))
        z = min(max(z, a), b)
    if flip:
        z = -z
    return min(max(mean + std * z, lo), hi)


def parse_dist(name: str, raw: Any) -> Dist:
    """Check and convert one ``[randomize]`` entry (an inline table or a bare number)."""
    where = f"[randomize] {name}"
    if isinstance(raw, (int, float)) and not isinstance(raw, bool):
        return Dist("fixed", (_number(where, "value", raw),))
    if not isinstance(raw, dict):
        raise InputError(f"{where} = {raw!r} is not allowed: write a number or a table such as "
                         f"{{ dist = \"uniform\", low = 1.0, high = 2.0 }}")
    kind = raw.get("dist")
    if kind not in DIST_KEYS:
        raise InputError(f"{where}: unknown distribution {kind!r}; known: {', '.join(DIST_NAMES)}")
    required, optional = DIST_KEYS[kind]
    keys = set(raw) - {"dist"}
    unknown = sorted(keys - set(required) - set(optional))
    if unknown:
        allowed = ", ".join(required + optional)
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)} for {kind}; allowed: {allowed}")
    missing = [k for k in required if k not in keys]
    if missing:
        raise InputError(f"{where}: a {kind} distribution needs {', '.join(missing)}")
    if kind in ("uniform", "loguniform"):
        lo, hi = _number(where, "low", raw["low"]), _number(where, "high", raw["high"])
        if not lo < hi:
            raise InputError(f"{where}: empty range: low = {lo:g} must be < high = {hi:g}")
        if kind == "loguniform" and lo <= 0:
            raise InputError(f"{where}: a loguniform distribution needs low > 0 (got {lo:g})")
        return Dist(kind, (lo, hi))
    if kind == "normal":
        mean, std = _number(where, "mean", raw["mean"]), _number(where, "std", raw["std"])
        if not std > 0:
            raise InputError(f"{where}: std = {std:g} is not allowed: it must be > 0")
        lo = _number(where, "low", raw["low"]) if "low" in raw else -math.inf
        hi = _number(where, "high", raw["high"]) if "high" in raw else math.inf
        if not lo < hi:
            raise InputError(f"{where}: empty range: low = {lo:g} must be < high = {hi:g}")
        return Dist(kind, (mean, std, lo, hi))
    if kind == "choice":
        vals = _numbers(where, "values", raw["values"])
        if "weights" not in raw:
            return Dist(kind, vals, len(vals))
        w = _numbers(where, "weights", raw["weights"])
        if len(w) != len(vals) or any(v < 0 for v in w) or not sum(w) > 0:
            raise InputError(f"{where}: weights must be {len(vals)} numbers >= 0 with a positive sum")
        total = math.fsum(w)
        return Dist(kind, vals + tuple(v / total for v in w), len(vals))
    if kind == "grid":
        if "values" in raw:
            if keys & {"low", "high", "num"}:
                raise InputError(f"{where}: give a grid either values or low, high, num, not both")
            return Dist(kind, _numbers(where, "values", raw["values"]))
        if not {"low", "high", "num"} <= keys:
            raise InputError(f"{where}: a grid needs values, or low, high and num")
        lo, hi = _number(where, "low", raw["low"]), _number(where, "high", raw["high"])
        num = raw["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise InputError(f"{where}: num = {num!r} is not allowed: it must be an integer >= 1")
        if num > 1 and not lo < hi:
            raise InputError(f"{where}: empty range: low = {lo:g} must be < high = {hi:g}")
        if num > GRID_INLINE:
            return Dist(kind, (lo, hi, float(num)), -1)
        return Dist(kind, tuple(float(v) for v in np.linspace(lo, hi, num)))
    return Dist("fixed", (_number(where, "value", raw["value"]),))


def parse_short(name: str, text: str) -> Dist:
    """``--randomize NAME=DIST:a,b,...``: uniform:low,high; loguniform:low,high;
    normal:mean,std[,low,high]; choice:v1,v2,...; grid:v1,v2,...; fixed:value."""
    kind, sep, rest = text.partition(":")
    kind = kind.strip()
    if not sep:
        raise InputError(f"--randomize {name}={text!r} is not allowed: write NAME=DIST:a,b (e.g. M=uniform:16,24)")
    try:
        nums = [float(v) for v in rest.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--randomize {name}={text!r} is not allowed: the arguments must be numbers") from None
    positional = {"uniform": ("low", "high"), "loguniform": ("low", "high"), "normal": ("mean", "std", "low", "high"),
                  "fixed": ("value",)}
    if kind in ("choice", "grid"):
        return parse_dist(name, {"dist": kind, "values": nums})
    if kind not in positional:
        raise InputError(f"[randomize] {name}: unknown distribution {kind!r}; known: {', '.join(DIST_NAMES)}")
    names = positional[kind]
    if len(nums) > len(names):
        raise InputError(f"--randomize {name}={text!r}: {kind} takes at most {len(names)} numbers ({', '.join(names)})")
    return parse_dist(name, {"dist": kind, **dict(zip(names, nums))})
