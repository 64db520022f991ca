"""``nnsmc run``: one closed-loop (or open-loop) simulation."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError
from .. import outputs
from ..systems import DEFAULT
from ..runner import preflight, run
from . import render_cmd
from .common import add_run_options, config_from_args, shown


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate one controller on one plant", description=__doc__)
    add_run_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (trajectory.csv, metrics.json, config.json)")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an existing output directory")
    p.add_argument("--force", action="store_true", help="run a sliding surface that check-surface rejects")
    p.add_argument("--video", metavar="FILE.mp4", default=None, help="after the run, render it as nnsmc render does (defaults)")
    render_cmd.add_gl_option(p)
    p.set_defaults(func=main)
    p.set_defaults(renders=lambda a: a.video is not None)  # nnsmc.cli.main chooses the GL backend first


def check_run_surface(cfg, force: bool = False) -> dict | None:
    """Admissibility of the run's sliding surface; refuses an inadmissible one unless ``force``."""
    from ..surface import Surface, admissibility

    surf = Surface.from_params(cfg.controller_params())
    if surf is None:
        return None
    verdict = admissibility(surf, cfg.nominal_params())
    if not verdict["stable"] and not force:
        raise InputError(f"sliding surface not admissible: {verdict['reason']} (nnsmc check-surface explains; --force runs it anyway)")
    if not verdict["stable"]:
        print(f"warning: running an inadmissible surface (--force): {verdict['reason']}", file=sys.stderr)
    return verdict


def summary(result) -> str:
    cfg = result.config
    m = result.metrics
    system = cfg.system_obj
    where = "" if cfg.system == DEFAULT else f"the {cfg.system}, "  # the default system keeps its line
    head = f"{cfg.controller} on {where}{cfg.plant}, scenario {cfg.scenario}, mass x{cfg.run['mass_scale'].value:g}"
    status = f"DIVERGED at t = {m['t_fail']:.3f} s ({result.reason})" if m["diverged"] else "completed"
    (x1, u1), _, (x3, u3), _ = system.coordinates
    un = system.input[1]
    return (f"{head}: {status}\n  |{x1}-yd| final {shown(m['y_err_final'])} {u1}, late max {shown(m['y_err_late_max'])} "
            f"{u1}, max|{x3}| {shown(m['theta_max'])} {u3}, settling {shown(m['settling_time_y'])} s, "
            f"max|u| {shown(m['u_max'])} {un}, chattering {shown(m['chattering'])} {un}/s")


def main(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    verdict = check_run_surface(cfg, force=args.force)
    # a controller that refuses its parameters (swingup's catch), a run too long to keep: before any file exists
    preflight(cfg, spool_dir=args.out)
    if args.video:
        from ..report import video
        video.preflight(args.video, made=args.out)  # a bad path or no ffmpeg: fail before the run
        outputs.refuse_existing(args.video, args.overwrite)
    out = outputs.prepare_dir(args.out, overwrite=args.overwrite)
    result = run(cfg, spool_dir=str(out))  # a trajectory too large for memory is spooled beside its files
    outputs.write_run(out, result)
    print(summary(result))
    print(f"  wrote {out}/trajectory.csv, metrics.json, config.json")
    if args.video and len(result.data) < 2:
        print(f"  no video: the run stopped at t = {result.t[-1]:g} s, before its first step")
    elif args.video:
        info = video.render_run(video.RunRecord.from_result(result), args.video)
        outputs.note_written(out, args.video)
        print(f"  wrote {info['path']} ({info['frames']} frames, {info['seconds']:.2f} s of video)")
    # A run that diverged has failed (exit 1); its files are still written.
    return 1 if result.diverged else 0
