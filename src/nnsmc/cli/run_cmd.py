"""``nnsmc run``: one closed-loop (or open-loop) simulation."""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import outputs
from ..runner import run
from ..versions import versions
from .common import add_run_options, config_from_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate one controller on one plant", description=__doc__)
    add_run_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (trajectory.csv, metrics.json, config.json)")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an existing output directory")
    p.set_defaults(func=main)


def write_run(out: Path, result, extra_config: dict | None = None) -> None:
    """Write ``trajectory.csv``, ``metrics.json`` and ``config.json`` of a finished run."""
    outputs.write_trajectory(out / "trajectory.csv", result.columns, result.data)
    outputs.write_json(out / "metrics.json", result.metrics)
    cfg = result.config.as_json() if result.config is not None else {}
    outputs.write_json(out / "config.json", {**cfg, **(extra_config or {}), "versions": versions()})


def summary(result) -> str:
    cfg = result.config
    m = result.metrics
    head = f"{cfg.controller} on {cfg.plant}, scenario {cfg.scenario}, mass x{cfg.run['mass_scale'].value:g}"
    status = f"DIVERGED at t = {m['t_fail']:.3f} s ({result.reason})" if m["diverged"] else "completed"

    def fmt(v):
        return "n/a" if v is None else f"{v:.4g}"

    return (f"{head}: {status}\n  |y-yd| final {fmt(m['y_err_final'])} m, late max {fmt(m['y_err_late_max'])} m, "
            f"max|theta| {fmt(m['theta_max'])} rad, settling {fmt(m['settling_time_y'])} s, "
            f"max|u| {fmt(m['u_max'])} N, chattering {fmt(m['chattering'])} N/s")


def main(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    out = outputs.prepare_dir(args.out, overwrite=args.overwrite)
    result = run(cfg)
    write_run(out, result)
    print(summary(result))
    print(f"  wrote {out}/trajectory.csv, metrics.json, config.json")
    # A run that diverged has failed (exit 1); its files are still written.
    return 1 if result.diverged else 0
