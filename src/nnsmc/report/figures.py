"""Figures of the reproduction (PNG, matplotlib's Agg backend)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..outputs import write_figure  # noqa: E402

COLORS = {"smc": "tab:red", "smc-sat": "tab:orange", "iansmc": "tab:blue", "nnsmc": "tab:green",
          "lqr": "tab:purple", "stsmc": "tab:brown"}
STYLE = {0.8: "--", 1.2: "-"}


def _finish(fig, ax, path, title: str, ylabel: str, xlim: float | None, ncol: int) -> Path:
    """Title, time axis, grid and legend of a one-axis time plot, then the PNG."""
    ax.set_title(title)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if xlim:
        ax.set_xlim(0, xlim)
    ax.legend(fontsize=8, ncol=ncol)
    return write_figure(fig, Path(path))


def _get(rec: dict, name: str) -> np.ndarray:
    if name in rec["_extra"]:
        return rec["_extra"][name]
    return rec["_data"][:, rec["_columns"].index(name)]


def compare(path: Path, records: list[dict], signal: str, title: str, ylabel: str, offset: float = 0.0,
            legend_key=lambda r: f"{r['controller']} (mass x{r['mass_scale']:g})", xlim: float | None = None) -> Path | None:
    """One signal of several runs against time (nothing is written for no runs)."""
    if not records:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    for r in records:
        y = _get(r, signal) - offset
        ax.plot(_get(r, "t"), y, STYLE.get(r["mass_scale"], "-"), color=COLORS.get(r["controller"]), lw=1.2,
                label=legend_key(r))
    return _finish(fig, ax, path, title, ylabel, xlim, ncol=2)


def multi(path: Path, rec: dict, signals: list[tuple[str, str]], title: str, xlim: float | None = None) -> Path:
    """Several signals of one run, one panel each."""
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
    return write_figure(fig, Path(path))


def overlay(path: Path, rec: dict, signals: list[tuple[str, str, str]], title: str, ylabel: str, xlim: float | None = None) -> Path:
    """Several signals of one run on one axis (e.g. ueq, ueq_nn, ueq_true)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, label, style in signals:
        ax.plot(_get(rec, "t"), _get(rec, name), style, lw=1.2, label=label)
    return _finish(fig, ax, path, title, ylabel, xlim, ncol=1)


def plant_difference(path: Path, pairs: list[tuple[str, np.ndarray, np.ndarray]]) -> Path:
    """|theta_analytic - theta_mujoco| against time for several runs (log scale)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, t, d in pairs:
        ax.semilogy(t, np.maximum(d, 1e-16), lw=1.0, label=label)
    ax.set_title("Analytic model vs MuJoCo twin, same closed loop: |dtheta|")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|theta_analytic - theta_mujoco| [rad]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    return write_figure(fig, Path(path))


def claims_bar(path: Path, values: dict[str, Any], title: str, ylabel: str, log: bool = False) -> Path:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    names = [k for k, v in values.items() if v is not None]
    vals = [values[k] for k in names]
    ax.bar(names, vals, color=[COLORS.get(n.split(" ")[0], "tab:gray") for n in names])
    if log:
        ax.set_yscale("log")
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    ax.tick_params(axis="x", labelrotation=20, labelsize=8)
    ax.grid(alpha=0.3, axis="y")
    return write_figure(fig, Path(path))
