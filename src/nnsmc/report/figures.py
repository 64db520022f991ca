"""Figures of the reproduction (PNG, matplotlib's Agg backend), and the helpers every nnsmc figure shares.

Each figure is built by a ``*_figure`` function that returns the matplotlib
``Figure`` (so tests can inspect its axes, labels and lines), and written by
the function of the same name without the suffix.  Shared conventions, one
helper each:

* :func:`series_styles`: distinct (colour, line style) pairs where a figure has
  more series than the ten colours of ``tab10`` (colours cycle first, then the
  line style changes);
* :func:`tidy`: plain tick labels on every numeric axis (``0.021``, never
  ``2.1×10⁻²`` or an offset such as ``+2``);
* :func:`scale_axis`: a log scale only where the values span at least
  :data:`LOG_MIN_SPAN` (a decade), linear otherwise;
* every axis label carries its unit in brackets (``[-]`` where dimensionless,
  ``[a.u.]`` for the sliding variable and the quantities measured in its
  units, which mix m/s and rad/s).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import ticker  # noqa: E402

from ..outputs import write_figure  # noqa: E402

COLORS = {"smc": "tab:red", "smc-sat": "tab:orange", "iansmc": "tab:blue", "nnsmc": "tab:green",
          "lqr": "tab:purple", "stsmc": "tab:brown"}
STYLE = {0.8: "--", 1.2: "-"}
# The ten colours of the series cycle and the line styles taken in turn once they are used up (chosen:
# matplotlib's tab10 and its four named styles give 40 distinct series).
CYCLE_COLORS = tuple(f"tab:{c}" for c in ("blue", "orange", "green", "red", "purple", "brown", "pink", "gray",
                                           "olive", "cyan"))
CYCLE_STYLES = ("-", "--", ":", "-.")
MAX_DIGITS = 6  # chosen: significant digits of a tick label; a narrower range is widened (constant to 6 digits)
LOG_MIN_SPAN = 10.0  # chosen: below one decade a log axis only shows one or two ticks; linear reads better
LOG_FLOOR = 1e-16  # chosen: an exact zero difference still shows on a log axis (round-off of 1 is 1.1e-16)
SLIDING_UNIT = "[a.u.]"  # S mixes alpha1 s1 [m/s] and alpha2 s2 [rad/s]: no single unit


def series_styles(n: int) -> list[tuple[str, str]]:
    """``n`` distinct ``(colour, line style)`` pairs: ten colours solid, then dashed, dotted, dash-dotted."""
    most = len(CYCLE_COLORS) * len(CYCLE_STYLES)
    if n > most:
        raise ValueError(f"{n} series: at most {most} can be told apart by colour and line style")
    return [(CYCLE_COLORS[i % len(CYCLE_COLORS)], CYCLE_STYLES[i // len(CYCLE_COLORS)]) for i in range(n)]


def _plain(value: float, _pos: Any = None) -> str:
    return f"{value:g}"


def _log_minor(axis: Any):
    """Label the minor ticks 2 and 5 of each decade while the axis spans under two decades."""
    def fmt(value: float, _pos: Any = None) -> str:
        lo, hi = sorted(axis.get_view_interval())
        if value <= 0 or lo <= 0 or hi / lo >= 100:
            return ""
        lead = round(value / 10 ** math.floor(math.log10(value)), 6)
        return f"{value:g}" if lead in (2.0, 5.0) else ""
    return ticker.FuncFormatter(fmt)


def _linear_labels(axis: Any):
    """Tick labels with just enough significant digits (at most :data:`MAX_DIGITS`) to tell ticks apart."""
    def fmt(value: float, _pos: Any = None) -> str:
        locs = np.asarray(axis.get_majorticklocs(), dtype=float)
        step = float(np.min(np.diff(locs))) if locs.size > 1 else abs(value) or 1.0
        if abs(value) < 1e-9 * step:
            return "0"  # a tick at zero computed as 1e-17
        digits = math.ceil(math.log10(max(np.max(np.abs(locs)), abs(value)) / step)) + 1 if step > 0 else MAX_DIGITS
        return f"{value:.{min(max(digits, 1), MAX_DIGITS)}g}"
    return ticker.FuncFormatter(fmt)


def _widen(ax: Any, which: str) -> None:
    """Widen a range too narrow for :data:`MAX_DIGITS` digits (a signal constant to round-off) around its middle."""
    lo, hi = ax.get_ylim() if which == "y" else ax.get_xlim()
    mag = max(abs(lo), abs(hi))
    if mag > 0 and abs(hi - lo) < mag * 10.0 ** (2 - MAX_DIGITS):
        mid, half = 0.5 * (lo + hi), 0.5 * mag * 10.0 ** (2 - MAX_DIGITS)
        (ax.set_ylim if which == "y" else ax.set_xlim)(mid - half, mid + half)


def tidy(fig: Any) -> Any:
    """Plain tick labels on every numeric axis of ``fig`` (category axes keep theirs); returns ``fig``.

    Labels are numbers as ``%g`` writes them (``0.021``, ``2e-10``), never mathtext
    (``2.1×10⁻²``) nor an offset (``+2``) printed apart from them.
    """
    for ax in fig.axes:
        for which, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            if not isinstance(axis.get_major_formatter(), (ticker.ScalarFormatter, ticker.LogFormatter)):
                continue  # bar and box plots: the controller names
            if axis.get_scale() == "log":
                axis.set_major_formatter(ticker.FuncFormatter(_plain))
                axis.set_minor_formatter(_log_minor(axis))
            elif axis.get_scale() == "linear":
                _widen(ax, which)
                axis.set_major_formatter(_linear_labels(axis))
    return fig


def scale_axis(ax: Any, values: Any, log: bool = True, axis: str = "y") -> bool:
    """Set a log scale on ``axis`` if ``log`` and the finite positive ``values`` span a decade; return whether."""
    v = np.asarray([x for x in np.ravel(np.asarray(values, dtype=float)) if math.isfinite(x) and x > 0])
    use = bool(log and v.size and v.max() >= LOG_MIN_SPAN * v.min())
    if use:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    return use


def _finish(fig, ax, title: str, ylabel: str, xlim: float | None, ncol: int):
    """Title, time axis, grid and legend of a one-axis time plot."""
    ax.set_title(title)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if xlim:
        ax.set_xlim(0, xlim)
    ax.legend(fontsize=8, ncol=ncol)
    return tidy(fig)


def _get(rec: dict, name: str) -> np.ndarray:
    if name in rec["_extra"]:
        return rec["_extra"][name]
    return rec["_data"][:, rec["_columns"].index(name)]


def _write(fig: Any, path: Path | str | None) -> Path | None:
    return None if fig is None else write_figure(fig, Path(path))


def run_styles(records: Sequence[dict]) -> list[tuple[str, str]]:
    """Each run's colour (its controller's) and line style (its mass scale's), or the series cycle
    where two runs would look the same."""
    pairs = [(COLORS.get(r["controller"], "tab:gray"), STYLE.get(r["mass_scale"], "-")) for r in records]
    return pairs if len(set(pairs)) == len(pairs) else series_styles(len(pairs))


def compare_figure(records: list[dict], signal: str, title: str, ylabel: str, offset: float = 0.0,
                   legend_key=lambda r: f"{r['controller']} (mass x{r['mass_scale']:g})", xlim: float | None = None):
    """One signal of several runs against time (``None`` for no runs)."""
    if not records:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    for r, (color, ls) in zip(records, run_styles(records)):
        ax.plot(_get(r, "t"), _get(r, signal) - offset, ls=ls, color=color, lw=1.2, label=legend_key(r))
    return _finish(fig, ax, title, ylabel, xlim, ncol=2)


LATE_WINDOW = 10.0  # chosen [s]: the second half of a 20 s run, where the claims' late errors are measured


def late_error_figure(records: list[dict], title: str, yd: float, window: float = LATE_WINDOW):
    """``y - yd`` in millimetres over the last ``window`` seconds of each run: the offsets the claims
    turn on (15-45 mm), invisible on a plot of the 2 m move (``None`` for no runs)."""
    if not records:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    for r, (color, ls) in zip(records, run_styles(records)):
        t, y = _get(r, "t"), _get(r, "y")
        keep = t >= t[-1] - window
        ax.plot(t[keep], (y[keep] - yd) * 1e3, ls=ls, color=color, lw=1.2,
                label=f"{r['controller']} (mass x{r['mass_scale']:g})")
    return _finish(fig, ax, title, "y - yd [mm]", None, ncol=2)


def compare(path: Path, records: list[dict], signal: str, title: str, ylabel: str, offset: float = 0.0,
            legend_key=lambda r: f"{r['controller']} (mass x{r['mass_scale']:g})", xlim: float | None = None) -> Path | None:
    """Write :func:`compare_figure` (nothing is written for no runs)."""
    return _write(compare_figure(records, signal, title, ylabel, offset, legend_key, xlim), path)


def multi_figure(rec: dict, signals: list[tuple[str, str]], title: str, xlim: float | None = None):
    """Several signals of one run, one panel each; ``signals`` are ``(column, label with its unit)``."""
    fig, axes = plt.subplots(len(signals), 1, figsize=(8, 2.2 * len(signals)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (name, label) in zip(axes, signals):
        ax.plot(_get(rec, "t"), _get(rec, name), lw=1.0)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    if xlim:
        axes[-1].set_xlim(0, xlim)
    return tidy(fig)


def multi(path: Path, rec: dict, signals: list[tuple[str, str]], title: str, xlim: float | None = None) -> Path:
    """Write :func:`multi_figure`."""
    return _write(multi_figure(rec, signals, title, xlim), path)


def overlay_figure(rec: dict, signals: list[tuple[str, str, str]], title: str, ylabel: str, xlim: float | None = None):
    """Several signals of one run on one axis (e.g. ueq, ueq_nn, ueq_true)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, label, style in signals:
        ax.plot(_get(rec, "t"), _get(rec, name), style, lw=1.2, label=label)
    return _finish(fig, ax, title, ylabel, xlim, ncol=1)


def overlay(path: Path, rec: dict, signals: list[tuple[str, str, str]], title: str, ylabel: str, xlim: float | None = None) -> Path:
    """Write :func:`overlay_figure`."""
    return _write(overlay_figure(rec, signals, title, ylabel, xlim), path)


def plant_difference_figure(pairs: list[tuple[str, np.ndarray, np.ndarray]]):
    """|theta_analytic - theta_mujoco| against time for several runs (log scale), each series its own style."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for (label, t, d), (color, ls) in zip(pairs, series_styles(len(pairs))):
        ax.semilogy(t, np.maximum(d, LOG_FLOOR), color=color, ls=ls, lw=1.0, label=label)
    ax.set_title("Analytic model vs MuJoCo twin, same closed loop: |dtheta|")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|theta_analytic - theta_mujoco| [rad]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    return tidy(fig)


def plant_difference(path: Path, pairs: list[tuple[str, np.ndarray, np.ndarray]]) -> Path:
    """Write :func:`plant_difference_figure`."""
    return _write(plant_difference_figure(pairs), path)


def claims_bar_figure(values: dict[str, Any], title: str, ylabel: str, log: bool = False):
    """One bar per named value (``None`` left out), coloured by the controller its name starts with."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    names = [k for k, v in values.items() if v is not None]
    vals = [values[k] for k in names]
    ax.bar(names, vals, color=[COLORS.get(n.split(" ")[0], "tab:gray") for n in names])
    scale_axis(ax, vals, log)
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    ax.tick_params(axis="x", labelrotation=20, labelsize=8)
    ax.grid(alpha=0.3, axis="y")
    return tidy(fig)


def claims_bar(path: Path, values: dict[str, Any], title: str, ylabel: str, log: bool = False) -> Path:
    """Write :func:`claims_bar_figure`."""
    return _write(claims_bar_figure(values, title, ylabel, log), path)


VERDICT_COLORS = {"holds": "tab:green", "partly": "gold", "does not hold": "tab:red", "not judged": "0.7"}


def sensitivity_strip_figure(claims: Sequence[Any], sens: dict[str, Any]):
    """Each claim's verdict (rows) over the family of designs (columns, sorted by the claim's deciding
    parameter where it has one); the fair designs' verdict and the deciding parameter in the row label."""
    from matplotlib.patches import Patch

    n = len(sens["designs"])
    fig, axes = plt.subplots(len(claims), 1, figsize=(9.0, 0.55 * len(claims) + 1.8), squeeze=False)
    for ax, c, verdicts, s in zip(axes[:, 0], claims, zip(*sens["verdicts"]), sens["claims"]):
        deciding = (s.get("deciding") or {}).get("parameter")
        order = sorted(range(n), key=lambda j: sens["designs"][j]["factors"][deciding]) if deciding else list(range(n))
        for x, j in enumerate(order):
            ax.add_patch(plt.Rectangle((x, 0), 0.95, 1, color=VERDICT_COLORS.get(verdicts[j], "0.7")))
        ax.set_xlim(0, n)
        ax.set_ylim(0, 1)
        ax.set_yticks([])
        ax.set_xticks([])
        label = f"claim {c.id} (fair design:\n{c.verdict})" + (f"\nsorted by {deciding}" if deciding else "")
        ax.set_ylabel(label, rotation=0, ha="right", va="center", fontsize=8)
        for side in ("top", "right", "left", "bottom"):
            ax.spines[side].set_visible(False)
    axes[-1, 0].set_xlabel(f"designs of the family ({n}; each row sorted by its claim's deciding parameter, low to high)")
    fig.legend(handles=[Patch(color=v, label=k) for k, v in VERDICT_COLORS.items()], loc="upper center", ncol=4,
               fontsize=8, frameon=False, bbox_to_anchor=(0.6, 0.95))
    fig.suptitle("Each claim's verdict over the family of admissible designs", fontsize=10, y=0.99)
    fig.subplots_adjust(left=0.24, right=0.98, top=0.82, bottom=0.1, hspace=0.35)
    return fig


def sensitivity_strip(path: Path, claims: Sequence[Any], sens: dict[str, Any]) -> Path | None:
    return _write(sensitivity_strip_figure(claims, sens), path)
