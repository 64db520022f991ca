"""The reproduction's robustness section: every controller over a default randomised spec.

:func:`robustness_section` runs the packaged spec ``specs/robustness.toml``
(analytic plant; masses ±20 %, length ±10 %, ``theta0`` in ±0.3 rad, all of the
paper's disturbances with ``d2_phase ~ U(0, 2π)``; smc, smc-sat, iansmc, nnsmc,
lqr, stsmc) into ``out_dir/robustness/`` and returns the section's markdown
and its figures.  With the default ``n = 200`` it takes about 15 s on 2 cores.
"""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

from .. import outputs
from ..report import markdown as md
from .executors import run_sweep
from .report import plot_metrics, plot_success, replay_command, summary_table, worst_runs
from .spec import SweepSpec, load_spec
from .store import MANIFEST, read_results

SPEC_NAME = "robustness.toml"


def spec_path() -> Path:
    """Path of the packaged default robustness spec."""
    return Path(str(resources.files("nnsmc.sweep") / "specs" / SPEC_NAME))


def default_spec(n: int | None = None, seed: int | None = None) -> SweepSpec:
    return load_spec(spec_path(), n=n, seed=seed, chunk=n)


def robustness_section(out_dir: str | Path, n: int | None = None, seed: int = 0, workers: int | None = None,
                       progress: bool = False) -> tuple[str, list[Path]]:
    """Run the default robustness sweep and return ``(markdown, figure paths)``.

    Parameters
    ----------
    out_dir : path
        The report's directory: the sweep goes to ``out_dir/robustness/``, the
        figures to ``out_dir/figures/robustness_*.png`` (linked relative to ``out_dir``).
    n : int, optional
        Runs per controller (default: the spec's, 200).
    seed : int
        Sweep seed.
    workers : int, optional
        Local processes (default: every core).
    """
    out_dir = Path(out_dir)
    spec = default_spec(n, seed)
    sweep_dir = out_dir / "robustness"
    manifest = sweep_dir / MANIFEST
    if manifest.is_file() and outputs.read_json(manifest).get("digest") != spec.digest():
        shutil.rmtree(sweep_dir)  # an earlier reproduction with another n or seed: ours to replace
    summary = run_sweep(spec, sweep_dir, workers=workers, progress=progress)
    df, _ = read_results(sweep_dir)
    rows = summary_table(df, spec)
    figs_dir = out_dir / "figures"
    figs_dir.mkdir(parents=True, exist_ok=True)
    figs = [plot_success(figs_dir / "robustness_success.png", rows,
                         f"Success over {spec.n} randomised plants per controller (analytic)"),
            plot_metrics(figs_dir / "robustness_metrics.png", df, spec)]
    lines = [
        "## Robustness over randomised plants", "",
        f"Each controller ran {spec.n} times on the analytic plant, every run with its own true plant, start and "
        f"disturbance phase drawn from `{SPEC_NAME}` (seed {spec.seed}): cart and bob masses uniform within ±20 % "
        f"of the paper's (M ∈ [16, 24] kg, m ∈ [1.44, 2.16] kg), length within ±10 % (L ∈ [0.27, 0.33] m), "
        f"θ0 ∈ [−0.3, 0.3] rad, and all of the paper's disturbances (scenario `{spec.scenario}`) with "
        f"d2_phase ∈ [0, 2π).  The controllers keep the paper's nominal plant and their default designs.  "
        f"A run succeeds if it does not diverge, its late max |y − yd| (second half) is at most "
        f"{spec.success['y_err_late_max'] * 1e3:g} mm and its max |θ| at most {spec.success['theta_max']:g} rad.  "
        f"Success rates carry Wilson 95 % intervals.", ""]
    cells = []
    for r in rows:
        ymax = float(df[df.controller == r["controller"]].y_err_late_max.max()) * 1e3
        cells.append([r["controller"], f"{r['successes']}/{r['runs']}", f"{100 * r['rate']:.1f} %",
                      f"[{100 * r['low']:.1f}, {100 * r['high']:.1f}] %", r["diverged"],
                      f"{1e3 * r['y_late_median']:.1f} / {1e3 * r['y_late_p95']:.1f} / {ymax:.1f}",
                      f"{r['theta_max']:.3f}", f"{r['u_max']:.0f}"])
    lines += md.table(("controller", "successes", "rate", "Wilson 95 %", "diverged",
                       "late max |y−yd| median / 95 % / max [mm]", "max |θ| [rad]", "max |u| [N]"), cells)
    worst = [(r["controller"], worst_runs(df, r["controller"], 1)) for r in rows]
    lines += ["", "![Robustness: success rates](figures/robustness_success.png)", "",
              "![Robustness: metric distributions](figures/robustness_metrics.png)", "",
              f"{summary.runs} runs ({summary.ran} now, {summary.skipped} reused) in {summary.elapsed_s:.1f} s "
              f"({summary.steps_per_s:.3g} trial-steps/s, batched analytic engine).  The worst run of each controller "
              "replays alone (batched and single-run metrics side by side, and its trajectory) with:", "", "```"]
    lines += [replay_command(sweep_dir, c, int(w.iloc[0]["index"])) for c, w in worst if len(w)]
    lines += ["```", ""]
    return "\n".join(lines), figs
