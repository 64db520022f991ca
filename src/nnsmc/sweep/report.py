"""``nnsmc sweep-report DIR``: REPORT.md and PNG plots of a sweep's results.

* success rate per controller with its Wilson 95 % interval (``success_rate.png``);
* distributions of the main metrics per controller (``metrics.png``);
* for every randomised parameter, the success rate in bins of it and the late
  position error against it (``param_<name>.png``);
* the worst runs of each controller with the command that replays each alone.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import outputs
from ..errors import InputError
from ..params import shown
from ..outputs import write_figure
from .spec import SweepSpec, build_spec
from .store import SPEC_FILE, read_results

Z95 = 1.959963984540054  # standard normal quantile of 0.975
COLORS = {"smc": "tab:red", "smc-sat": "tab:orange", "iansmc": "tab:blue", "nnsmc": "tab:green",
          "lqr": "tab:purple", "stsmc": "tab:brown", "none": "tab:gray", "sine": "tab:olive"}
DIST_METRICS = (("y_err_late_max", "late max |y - yd| [m]", True), ("theta_max", "max |theta| [rad]", False),
                ("iae_y", "IAE of y [m s]", True), ("u_max", "max |u| [N]", True),
                ("chattering", "chattering [N/s]", True), ("settling_time_y", "settling time [s]", False))


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (``(nan, nan)`` for ``n = 0``)."""
    if n <= 0:
        return math.nan, math.nan
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    if k == 0:
        return 0.0, min(1.0, centre + half)  # exactly: centre = half when p = 0
    if k == n:
        return max(0.0, centre - half), 1.0
    return max(0.0, centre - half), min(1.0, centre + half)


def replay_command(out: str | Path, controller: str, index: int) -> str:
    """The command that replays one run of the sweep in ``out`` alone."""
    out = str(out).rstrip("/")
    return f"nnsmc sweep --spec {out}/{SPEC_FILE} --controller {controller} --index {index} --out {out}/replay/{controller}-{index}"


def summary_table(df, spec: SweepSpec) -> list[dict[str, Any]]:
    """One row per controller: runs, successes, rate, Wilson interval, diverged, error quantiles."""
    rows = []
    for c in spec.controllers:
        sub = df[df.controller == c]
        n, k = len(sub), int(sub.success.sum())
        lo, hi = wilson(k, n)
        ye = sub.y_err_late_max.to_numpy(dtype=float)
        ye = ye[np.isfinite(ye)]
        rows.append({"controller": c, "runs": n, "successes": k, "rate": k / n if n else math.nan, "low": lo,
                     "high": hi, "diverged": int(sub.diverged.sum()),
                     "y_late_median": float(np.median(ye)) if ye.size else math.nan,
                     "y_late_p95": float(np.quantile(ye, 0.95)) if ye.size else math.nan,
                     "theta_max": _finite_max(sub.theta_max), "u_max": _finite_max(sub.u_max)})
    return rows


def _finite_max(column) -> float:
    """The largest finite value, NaN when there is none (every run diverged at t = 0): no warning."""
    v = column.to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else math.nan


def worst_runs(df, controller: str, k: int):
    """The ``k`` worst runs: failed before succeeded, diverged first (earliest first), then largest error."""
    sub = df[df.controller == controller].copy()
    sub["_ok"] = sub.success.astype(int)
    sub["_div"] = (~sub.diverged.astype(bool)).astype(int)
    sub["_tf"] = sub.t_fail.fillna(math.inf)
    sub["_err"] = -sub.y_err_late_max.fillna(math.inf)
    return sub.sort_values(["_ok", "_div", "_tf", "_err", "index"]).head(k)


def _fmt(v: Any, spec: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return format(v, spec) if isinstance(v, float) else str(v)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_success(path: Path, rows: list[dict[str, Any]], title: str) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(4.5, 1.1 * len(rows) + 2), 3.6))
    x = np.arange(len(rows))
    rate = np.array([r["rate"] for r in rows]) * 100
    err = np.clip(np.array([[r["rate"] - r["low"], r["high"] - r["rate"]] for r in rows]).T * 100, 0.0, None)
    ax.bar(x, rate, color=[COLORS.get(r["controller"], "tab:gray") for r in rows], alpha=0.8)
    ax.errorbar(x, rate, yerr=err, fmt="none", ecolor="black", capsize=5, lw=1.2)
    for xi, r in zip(x, rows):
        ax.text(xi, 2, f"{r['successes']}/{r['runs']}", ha="center", va="bottom", fontsize=8, color="white")
    ax.set_xticks(x, [r["controller"] for r in rows])
    ax.set_ylim(0, 105)
    ax.set_ylabel("success rate [%] (Wilson 95 %)")
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    return write_figure(fig, path)


def plot_metrics(path: Path, df, spec: SweepSpec) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, (key, label, log) in zip(axes.flat, DIST_METRICS):
        data, names = [], []
        for c in spec.controllers:
            v = df[df.controller == c][key].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if log:
                v = v[v > 0]
            data.append(v if v.size else np.array([np.nan]))
            names.append(c)
        ax.boxplot(data, whis=(0, 100), widths=0.6)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=30, fontsize=8)
        if log and any(np.isfinite(d).any() for d in data):
            ax.set_yscale("log")
        ax.set_title(label, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Metric distributions per controller (box: quartiles, whiskers: min to max; finite values)", fontsize=10)
    return write_figure(fig, path)


def plot_parameter(path: Path, df, spec: SweepSpec, name: str, bins: int = 10) -> Path:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8))
    vals = df[name].to_numpy(dtype=float)
    uniq = np.unique(vals[np.isfinite(vals)])
    edges = uniq if len(uniq) <= bins else np.linspace(uniq[0], uniq[-1], bins + 1)
    for c in spec.controllers:
        sub = df[df.controller == c]
        x = sub[name].to_numpy(dtype=float)
        ok = sub.success.to_numpy(dtype=bool)
        col = COLORS.get(c, None)
        if len(uniq) <= bins:
            centres = uniq
            rates = [ok[x == u].mean() * 100 if (x == u).any() else np.nan for u in uniq]
        else:
            idx = np.clip(np.digitize(x, edges[1:-1]), 0, bins - 1)
            centres = 0.5 * (edges[:-1] + edges[1:])
            rates = [ok[idx == b].mean() * 100 if (idx == b).any() else np.nan for b in range(bins)]
        a1.plot(centres, rates, "o-", color=col, label=c, ms=3)
        err = sub.y_err_late_max.to_numpy(dtype=float)
        div = sub.diverged.to_numpy(dtype=bool) | ~np.isfinite(err)
        a2.scatter(x[~div], err[~div], s=6, color=col, alpha=0.6, label=c)
        if div.any():
            a2.scatter(x[div], np.full(div.sum(), spec.success["y_err_late_max"] * 20), marker="x", s=14, color=col)
    a1.set_xlabel(name)
    a1.set_ylabel("success rate [%]")
    a1.set_ylim(-5, 105)
    a1.grid(alpha=0.3)
    a1.legend(fontsize=7, ncol=2)
    a2.axhline(spec.success["y_err_late_max"], color="black", lw=0.8, ls="--")
    a2.set_yscale("log")
    a2.set_xlabel(name)
    a2.set_ylabel("late max |y - yd| [m] (x: diverged)")
    a2.grid(alpha=0.3)
    fig.suptitle(f"Success and error against {name} ({spec.randomize[name].describe()})", fontsize=10)
    return write_figure(fig, path)


def describe_spec(spec: SweepSpec) -> list[str]:
    """Markdown lines describing what the sweep randomised and held fixed."""
    lines = [f"- plant **{spec.plant}**, scenario `{spec.scenario}`, {spec.n} runs per controller, seed {spec.seed}, "
             f"duration {spec.run['duration']:g} s at dt = {spec.run['dt']:g} s, yd = {spec.run['yd']:g} m, "
             f"design `{spec.design}`"]
    if spec.randomize:
        lines.append("- per run (true plant, scenario, start): " + ", ".join(
            f"`{k}` {d.describe()}" for k, d in spec.randomize.items()))
    lines.append("- the controllers keep their nominal plant (" + ", ".join(
        f"{k} = {v:g}" for k, v in spec.base_params.as_dict().items() if k in ("M", "m", "L")) +
        (f", {', '.join(f'{k} = {v}' for k, v in spec.nominal.items())}" if spec.nominal else "") + ") and their default gains"
        + (f" except {spec.controller_params}" if spec.controller_params else ""))
    lines.append(f"- **success**: not diverged, late max |y − yd| ≤ {spec.success['y_err_late_max']:g} m "
                 f"(second half of the run) and max |θ| ≤ {spec.success['theta_max']:g} rad")
    return lines


def write_report(out: str | Path, worst: int = 5) -> dict[str, Any]:
    """Write ``REPORT.md`` and ``figures/*.png`` of the sweep in ``out``."""
    out = Path(out)
    df, manifest = read_results(out)
    try:
        spec = build_spec(manifest["spec"])
    except (KeyError, TypeError, ValueError, AttributeError) as exc:  # an edited manifest; InputError passes
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{out / 'manifest.json'}: its spec is not a sweep spec ({type(exc).__name__}: "
                         f"{shown(str(exc))})") from None
    figs_dir = out / "figures"
    figs_dir.mkdir(exist_ok=True)
    rows = summary_table(df, spec)
    figs = [plot_success(figs_dir / "success_rate.png", rows, f"Success rate, {spec.plant} plant, {spec.scenario}"),
            plot_metrics(figs_dir / "metrics.png", df, spec)]
    for name in spec.randomised:
        figs.append(plot_parameter(figs_dir / f"param_{name}.png", df, spec, name))
    complete = len(df) == spec.n * len(spec.controllers)
    lines = ["# Sweep report", "", *describe_spec(spec),
             f"- {len(df)} of {spec.n * len(spec.controllers)} runs finished" + ("" if complete else " (the sweep is not complete)"),
             f"- manifest digest `{manifest['digest'][:16]}`, nnsmc {manifest['versions'].get('nnsmc')}, "
             f"mujoco {manifest['versions'].get('mujoco')}, numpy {manifest['versions'].get('numpy')}", "",
             "## Success rate", "",
             "| controller | runs | successes | rate | Wilson 95 % | diverged | late max \\|y−yd\\| median / 95 % [mm] | max \\|θ\\| [rad] | max \\|u\\| [N] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['controller']} | {r['runs']} | {r['successes']} | {100 * r['rate']:.1f} % | "
                     f"[{100 * r['low']:.1f}, {100 * r['high']:.1f}] % | {r['diverged']} | "
                     f"{1e3 * r['y_late_median']:.1f} / {1e3 * r['y_late_p95']:.1f} | {_fmt(r['theta_max'], '.3f')} | "
                     f"{_fmt(r['u_max'], '.0f')} |")
    lines += ["", "![success rate](figures/success_rate.png)", "", "## Metric distributions", "",
              "![metrics](figures/metrics.png)", ""]
    if spec.randomised:
        lines += ["## Against each randomised parameter", ""]
        lines += [f"![{name}](figures/param_{name}.png)" for name in spec.randomised] + [""]
    lines += ["## Worst runs", "",
              "Failed runs first (diverged first, earliest failure first), then the largest late error. "
              "Each command replays the run alone: it prints the batched metrics (this table's) beside those of "
              "`nnsmc run`'s code path and writes the run's trajectory.", ""]
    params = list(spec.randomised)
    for c in spec.controllers:
        w = worst_runs(df, c, worst)
        if not len(w):
            continue
        lines += [f"### {c}", "", "| index | " + " | ".join(params) + " | late max \\|y−yd\\| [m] | max \\|θ\\| [rad] | outcome |",
                  "|---|" + "---|" * len(params) + "---|---|---|"]
        cmds = []
        for _, r in w.iterrows():
            outcome = "success" if r.success else str(r.failure)
            lines.append(f"| {int(r['index'])} | " + " | ".join(f"{float(r[p]):.4g}" for p in params) +
                         f" | {_fmt(_num(r.y_err_late_max))} | {_fmt(_num(r.theta_max))} | {outcome} |")
            cmds.append(replay_command(out, c, int(r["index"])))
        lines += ["", "```", *cmds, "```", ""]
    path = outputs.write_atomic(out / "REPORT.md", "\n".join(lines) + "\n")
    return {"report": path, "figures": figs, "figures_dir": figs_dir, "summary": rows}


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None
