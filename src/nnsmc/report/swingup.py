"""The report's swing-up section: ``swingup`` from hanging, caught by every stabilising controller.

:func:`swingup_section` runs ``swingup`` (x0 = (0, 0, π, 0), rail ±3 m,
scenario none, mass scale 1.2, 20 s) with each of the six stabilising
controllers as ``catch`` on both plants, writes the runs under
``out/runs/swingup-<catch>-m1.2-<plant>/``, a figure of the IANSMC catch
(wrapped θ, y, u and the pendulum's energy against time, both plants), a
video of the MuJoCo run with the analytic run as a ghost, and returns the
section's markdown and its ``(file, caption)`` pairs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..outputs import write_figure
from . import markdown as md
from .runs import pool_map_async

from ..controllers.swingup import UPRIGHT_TOL

CATCHERS = ("iansmc", "smc-sat", "smc", "nnsmc", "lqr", "stsmc")
PLANTS = ("analytic", "mujoco")
MASS_SCALE = 1.2
DURATION = 20.0
VIDEO_END = 8.0  # [s]: swing, hand-over (about 3 s) and the first seconds of balancing


def run_id(catch: str, plant: str) -> str:
    return f"swingup-{catch}-m{MASS_SCALE:g}-{plant}"


def _one(args: tuple[str, str, str]) -> dict[str, Any]:
    """Run one swing-up and write its files; return its metrics and the signals of the figure."""
    from ..outputs import write_run
    from ..config import resolve
    from ..runner import run

    catch, plant, out = args
    cfg = resolve(plant=plant, controller="swingup", run_values={"mass_scale": MASS_SCALE, "duration": DURATION},
                  sets={"catch": catch})
    result = run(cfg)
    d = Path(out) / "runs" / run_id(catch, plant)
    d.mkdir(parents=True, exist_ok=True)
    write_run(d, result)
    y = result.x[:, 0]
    rec: dict[str, Any] = {"catch": catch, "plant": plant, "metrics": result.metrics,
                           "y_abs_max": float(np.nanmax(np.abs(y))), "rail": cfg.run["rail"].value,
                           "mgl": cfg.nominal_params().m * cfg.nominal_params().g * cfg.nominal_params().lc}
    if catch == "iansmc":
        keep = ("t", "y", "theta", "u", "energy")
        rec["_signals"] = {k: result.column(k) for k in keep}
    return rec


def start_runs(out_dir: str | Path, workers: int = 1) -> Callable[[], list[dict[str, Any]]]:
    """Start the section's runs (:func:`.runs.pool_map_async`); returns the function that waits for their records."""
    jobs = [(c, p, str(out_dir)) for c in CATCHERS for p in PLANTS]
    return pool_map_async(_one, jobs, workers)


def swingup_figure(recs: list[dict[str, Any]]):
    """The catch of each run in ``recs`` (one per plant): |wrap(θ)|, y, u and E/(m g l) against time."""
    from . import figures  # selects matplotlib's Agg backend

    plt = figures.plt
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    styles = {"analytic": ("tab:gray", "--"), "mujoco": ("tab:blue", "-")}
    for rec in recs:
        s = rec["_signals"]
        color, ls = styles[rec["plant"]]
        th = np.abs(np.remainder(s["theta"] + np.pi, 2 * np.pi) - np.pi)  # no jumps at ±π
        kw = dict(color=color, ls=ls, lw=1.1, label=rec["plant"])
        axes[0].plot(s["t"], th, **kw)
        axes[1].plot(s["t"], s["y"], **kw)
        axes[2].plot(s["t"], s["u"], **kw)
        axes[3].plot(s["t"], s["energy"] / rec["mgl"], **kw)
        tc = rec["metrics"].get("t_catch")
        if tc is not None:
            for ax in axes:
                ax.axvline(tc, color=color, lw=0.8, ls=":")
    axes[0].axhspan(0.0, UPRIGHT_TOL, color="tab:green", alpha=0.3, lw=0)
    axes[0].set_ylabel("|wrap(θ)| [rad]")
    axes[1].set_ylabel("y [m]")
    axes[1].axhline(2.0, color="tab:green", lw=0.8)
    axes[2].set_ylabel("u [N]")
    axes[3].set_ylabel("E / (m g l) [-]")
    axes[3].axhline(0.0, color="tab:green", lw=0.8)
    axes[3].set_xlabel("t [s]")
    axes[3].set_xlim(0.0, 10.0)  # the rest of the 20 s run is flat
    axes[0].set_title(f"Swing-up from θ = π, caught by IANSMC (mass x{MASS_SCALE:g}; dotted: hand-over)")
    axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    return figures.tidy(fig)


def _fmt(v: Any, spec: str = ".3g") -> str:
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def swingup_section(out_dir: str | Path, workers: int = 1, videos: bool = True,
                    runs: Callable[[], list[dict[str, Any]]] | None = None) -> tuple[str, list[tuple[str, str]]]:
    """Run the swing-ups and write the figure and video; return ``(markdown, [(file, caption), ...])``.

    Paths in the markdown and the list are relative to ``out_dir``.  Without an
    OpenGL backend or ffmpeg the video is left out and the markdown says why.
    """
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    recs = (runs or start_runs(out, workers))()
    by = {(r["catch"], r["plant"]): r for r in recs}
    made: list[tuple[str, str]] = []
    fig_name = "figures/swingup.png"
    write_figure(swingup_figure([by[("iansmc", p)] for p in PLANTS]), out / fig_name)
    fig_caption = ("Swing-up from hanging caught by IANSMC: |wrap(θ)| (green: the 0.05 rad band), cart position, "
                   "force and the pendulum's energy, both plants, first 10 s")
    made.append((fig_name, fig_caption))
    from .compare import compare_video
    from .video import optional_video, report_settings

    dirs = [out / "runs" / run_id("iansmc", "mujoco"), out / "runs" / run_id("iansmc", "analytic")]
    settings = report_settings(end=VIDEO_END, workers=workers)
    why = optional_video(videos, out, "swingup_iansmc.mp4", lambda path: compare_video(dirs, path, settings, ghost=True))
    if why is None:
        made.append(("videos/swingup_iansmc.mp4",
                     f"Swing-up and IANSMC catch on MuJoCo, the analytic run as a ghost, first {VIDEO_END:g} s"))
    video_note = "" if why is None else f"\n(No video: {why}.)\n"

    lines = [
        "## Swing-up from hanging (beyond the paper)",
        "",
        "`swingup`: energy-based swing-up (Åström-Furuta, cart acceleration ≤ 4 m/s², a weak spring-damper "
        "towards yd = 2 m) handing over once to the stabilising controller `--catch NAME` when "
        "|wrap(θ)| < 0.3 rad and |E| < 0.1 m g l (docs/beyond.md).  Start (0, 0, π, 0), rail ±3 m (leaving it "
        f"fails the run), scenario none, mass scale {MASS_SCALE:g} (the controllers' model is 20 % light), "
        f"{DURATION:g} s, dt = 1 ms.  t_upright: from then on |wrap(θ)| ≤ {UPRIGHT_TOL:g} rad to the end.",
        "",
    ]
    rows = []
    for c in CATCHERS:
        for p in PLANTS:
            m = by[(c, p)]["metrics"]
            ok = not m["diverged"] and m.get("t_upright") is not None
            result = "holds" if ok else f"fails: {m.get('reason')}"
            rows.append([c, p, _fmt(m.get("t_catch")), _fmt(m.get("t_upright")), _fmt(m.get("y_err_final"), ".2g"),
                         _fmt(by[(c, p)]["y_abs_max"], ".3f"), _fmt(m.get("u_max"), ".0f"), result])
    lines += md.table(("catch", "plant", "hand-over t [s]", "upright from t [s]", "final |y − 2| [m]", "max |y| [m]",
                       "max |u| [N]", "result"), rows)
    lines += ["", f"![{fig_caption}]({fig_name})", ""]
    for name, caption in made[1:]:
        lines.append(f"Video: [{name}]({name}) ({caption}).")
    lines.append(video_note)
    return "\n".join(lines) + "\n", made
