"""Overlay figures of recorded runs: ``nnsmc plot`` (any runs) and ``nnsmc compare`` (two plants).

Both functions return a matplotlib :class:`~matplotlib.figure.Figure` (not drawn
through pyplot, so no GUI backend is involved) for the caller to inspect or to
write with :func:`nnsmc.outputs.write_figure`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..errors import InputError
from .figures import LOG_FLOOR, SLIDING_UNIT, series_styles, tidy  # the house's series cycle and plain ticks

_S = SLIDING_UNIT.strip("[]")  # S mixes m/s and rad/s: no single unit

# Units of the trajectory columns nnsmc writes (runner.BASE_COLUMNS, the controllers'
# signals, the fault columns).  A column not listed (a plugin's signal) is labelled as
# having no declared unit: nnsmc cannot know it.
UNITS = {
    "t": "s", "y": "m", "y_dot": "m/s", "theta": "rad", "theta_dot": "rad/s", "u": "N",
    "u_cmd": "N", "u_raw": "N", "ueq": "N", "ueq_nn": "N", "usw": "N",
    "y_meas": "m", "y_dot_meas": "m/s", "theta_meas": "rad", "theta_dot_meas": "rad/s",
    # the sliding variable and what the networks and the super-twisting term hold, in its units
    "S": _S, "m_mean": _S, "sigma_mean": _S, "w": _S, "w_norm": _S, "psi_bar": _S, "lqr_cost": _S,
    "energy": "J", "handed_over": "0 or 1",
}
NO_UNIT = "unit not declared"

# Chosen: |difference| is drawn no lower than this on a log axis (an exact zero,
# the plants agreeing to the bit, would otherwise vanish from the plot); about
# the round-off of a double of order one.


LEGEND_ROWS = 5  # chosen: a legend of more runs than this takes two columns, to keep the top panel visible


def axis_label(column: str) -> str:
    """``"theta [rad]"``: the column's name and unit."""
    return f"{column} [{UNITS.get(column, NO_UNIT)}]"


# chosen: beyond this a run has diverged numerically, and matplotlib cannot place ticks on such a range
PLOT_LIMIT = 1e100


@dataclass(frozen=True)
class Series:
    """One recorded run to draw: its columns, rows and label."""

    label: str
    columns: tuple[str, ...]
    data: np.ndarray

    def column(self, name: str) -> np.ndarray:
        """The column as drawn: values beyond ``PLOT_LIMIT`` are left out (NaN; the files keep them)."""
        v = self.data[:, self.columns.index(name)]
        with np.errstate(invalid="ignore"):
            return np.where(np.abs(v) <= PLOT_LIMIT, v, np.nan) if name != "t" else v


def describe(config: dict[str, Any]) -> dict[str, str]:
    """What tells runs apart, from a run's ``config.json``: controller, plant, scenario, mass factor, design."""
    run = config.get("run") if isinstance(config.get("run"), dict) else {}
    entry = run.get("mass_scale")
    scale = entry.get("value", 1.0) if isinstance(entry, dict) else 1.0
    shown = f"{scale:g}" if isinstance(scale, (int, float)) else str(scale)  # a hand-edited file: as written
    return {"controller": str(config.get("controller", "?")), "plant": str(config.get("plant", "?")),
            "scenario": f"scenario {config.get('scenario', '?')}", "mass": f"mass x{shown}",
            "design": f"design {config.get('design', 'default')}"}


def run_labels(configs: Sequence[dict[str, Any]], sources: Sequence[str | Path]) -> tuple[list[str], str]:
    """Each run's label (what differs between the runs) and the title (what they share).

    Where the described fields do not tell two runs apart, their directories do.
    """
    fields = [describe(c) for c in configs]
    keys = list(fields[0]) if fields else []
    differ = [k for k in keys if len({f[k] for f in fields}) > 1]
    shared = [fields[0][k] for k in keys if k not in differ and fields[0][k] != "design default"]
    labels = [" · ".join(f[k] for k in differ) for f in fields]
    if len(set(labels)) < len(labels) or not differ:
        labels = [f"{Path(s).name}: {lab}" if lab else Path(s).name for s, lab in zip(sources, labels)]
    if len(set(labels)) < len(labels):  # two directories of one name: their full paths
        labels = [f"{s}: {lab}" for s, lab in zip(sources, labels)]
    return labels, " · ".join(shared)


def overlay(series: Sequence[Series], columns: Sequence[str], window: tuple[float, float] | None = None,
            title: str = "", units: dict[str, str] | None = None) -> Figure:
    """One panel per column, every run on each, against time; ``window`` = (t0, t1) [s] limits the rows;
    ``units``: the units of a system's own columns (beside :data:`UNITS`)."""
    known = {**UNITS, **(units or {})}
    fig = Figure(figsize=(8, 1.2 + 2.2 * len(columns)))
    axes = fig.subplots(len(columns), 1, sharex=True, squeeze=False)[:, 0]
    try:
        styles = series_styles(len(series))
    except ValueError as exc:  # more runs than colour and style pairs
        raise InputError(f"cannot draw {len(series)} runs apart: {exc}") from None
    for s, (color, style) in zip(series, styles):
        t = s.column("t")
        keep = np.ones(len(t), dtype=bool) if window is None else (t >= window[0]) & (t <= window[1])
        for ax, name in zip(axes, columns):
            ax.plot(t[keep], s.column(name)[keep], color=color, linestyle=style, lw=1.1, label=s.label)
    for ax, name in zip(axes, columns):
        ax.set_ylabel(f"{name} [{known.get(name, NO_UNIT)}]")
        ax.grid(alpha=0.3)
    if window is not None:
        # the window, cut to the runs' times: a limit of 1e308 s overflowed matplotlib's tick locator
        times = np.concatenate([s.column("t") for s in series]) if series else np.zeros(0)
        times = times[np.isfinite(times)]
        lo, hi = (max(window[0], times.min()), min(window[1], times.max())) if times.size else window
        axes[-1].set_xlim(*((lo, hi) if lo < hi else window))
    axes[-1].set_xlabel(axis_label("t"))
    axes[0].legend(fontsize=7, ncol=2 if len(series) > LEGEND_ROWS else 1)
    if title:
        axes[0].set_title(title)
    return tidy(fig)


COMPARED = ("y", "theta", "u")  # the columns of compare.png for the cart-pendulum: x1, x3 and the force


def plant_overlay(analytic: Series, mujoco: Series, title: str = "", units: dict[str, str] | None = None) -> Figure:
    """``x1``, ``x3``, ``u`` of both plants (left; ``y``, ``theta``, ``u`` for the cart-pendulum) and
    ``|analytic - mujoco|`` on a log axis (right); ``units``: the units of a system's coordinates.

    Rows are compared by index (both are the state at ``t_k = k dt``) over the rows both runs have.
    """
    n = min(len(analytic.data), len(mujoco.data))
    t = analytic.column("t")[:n]
    known = {**UNITS, **(units or {})}
    compared = (analytic.columns[1], analytic.columns[3], "u")
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(len(compared), 2, sharex=True)
    for row, name in zip(axes, compared):
        a, m = analytic.column(name), mujoco.column(name)
        row[0].plot(analytic.column("t"), a, color="tab:blue", lw=1.4, label=analytic.label)
        row[0].plot(mujoco.column("t"), m, color="tab:orange", linestyle="--", lw=1.1, label=mujoco.label)
        row[0].set_ylabel(f"{name} [{known.get(name, NO_UNIT)}]")
        with np.errstate(invalid="ignore"):
            d = np.maximum(np.abs(a[:n] - m[:n]), LOG_FLOOR)
        row[1].semilogy(t, d, color="tab:red", lw=1.0)
        row[1].set_ylabel(f"|d{name}| [{known.get(name, NO_UNIT)}]")
        for ax in row:
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("both plants")
    axes[0, 1].set_title("|analytic - mujoco| (log)")
    for ax in axes[-1]:
        ax.set_xlabel(axis_label("t"))
    if title:
        fig.suptitle(title)
    return tidy(fig)
