"""``nnsmc render``: headless MP4 video (and PNG poster) of recorded runs.

    nnsmc render DIR [--out FILE.mp4] [--poster FILE.png] [--width 640] [--height 480]
                     [--fps 30] [--camera track|free|wide|NAME] [--start S] [--end S]
                     [--gl osmesa|egl] [--workers N]
    nnsmc render --compare DIR1 DIR2 ... --out FILE.mp4 [--ghost]

A frame shows the recorded state at its time: the cart-following camera, the
target marker, an arrow proportional to the force and a caption.  The GL
backend is OSMesa unless ``--gl egl``, ``MUJOCO_GL`` or a missing libOSMesa
says otherwise (nnsmc.report.gl).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import outputs
from ..errors import InputError
from .common import bounded_int


def _pixels(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number of pixels: {text!r}") from None


def add_gl_option(p: argparse.ArgumentParser) -> None:
    """``--gl``; ``nnsmc.cli.main`` reads it before anything imports mujoco."""
    p.add_argument("--gl", choices=("osmesa", "egl"), default=None,
                   help="OpenGL backend (default: MUJOCO_GL if set, else osmesa, else egl)")


def add_video_options(p: argparse.ArgumentParser) -> None:
    from ..report.video import CAMERA, FPS, HEIGHT, SAMPLES, WIDTH, default_workers

    g = p.add_argument_group("video")
    g.add_argument("--width", type=_pixels, default=WIDTH, help=f"pixels, even (default {WIDTH}; per panel)")
    g.add_argument("--height", type=_pixels, default=HEIGHT, help=f"pixels, even (default {HEIGHT}; per panel)")
    g.add_argument("--fps", type=float, default=FPS, help=f"frames per second of video and of sampling (default {FPS:g})")
    g.add_argument("--camera", default=CAMERA, help=f"camera of the model, 'free' (follows the cart) or 'wide' (fixed, start to target); default {CAMERA}, the model's cart-following camera")
    g.add_argument("--start", type=float, default=None, metavar="S", help="first simulated time shown [s] (default: start of the run)")
    g.add_argument("--end", type=float, default=None, metavar="S", help="last simulated time shown [s] (default: end of the run)")
    g.add_argument("--samples", type=int, default=SAMPLES, choices=(0, 2, 4, 8),
                   help=f"multisample anti-aliasing (default {SAMPLES}: off, 1.7x faster on a CPU renderer)")
    g.add_argument("--workers", type=bounded_int(1, 256), default=default_workers(),
                   help=f"render processes (default min(2, cores) = {default_workers()})")
    add_gl_option(g)


def settings_from_args(args: argparse.Namespace):
    from ..report.video import VideoSettings

    return VideoSettings(width=args.width, height=args.height, fps=args.fps, camera=args.camera,
                         start=args.start, end=args.end, workers=args.workers, gl=args.gl, samples=args.samples)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("render", help="MP4 video or PNG poster of recorded runs (headless)", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", nargs="?", metavar="DIR", help="run directory written by nnsmc run")
    p.add_argument("--out", metavar="FILE.mp4", help="video file (default DIR/video.mp4; required with --compare)")
    p.add_argument("--poster", metavar="FILE.png", help="also (or, without --out, only) write a PNG: 4 moments of the run, 2x2, tiles 3/4 of --width x --height")
    p.add_argument("--compare", nargs="+", metavar="DIR", help="side-by-side video of several run directories")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out or --poster file")
    p.add_argument("--ghost", action="store_true",
                   help="with --compare: draw the analytic run as a translucent ghost over the other run(s)")
    add_video_options(p)
    p.set_defaults(func=main, renders=lambda a: True)


def _report(info: dict) -> None:
    print(f"wrote {info['path']} ({info['frames']} frames, {info['width']}x{info['height']}, "
          f"{info['fps']:g} fps, {info['seconds']:.2f} s of video) in {info['wall']:.1f} s")


def main(args: argparse.Namespace) -> int:
    from ..report import video

    settings = settings_from_args(args)
    settings.check()
    out_default = str(Path(args.dir) / "video.mp4") if args.dir is not None and not args.compare else None
    for path in (args.out or (None if args.poster else out_default), args.poster):
        if path is not None:
            outputs.refuse_existing(path, args.overwrite)
    if args.compare:
        if args.dir is not None:
            raise InputError("give either DIR or --compare DIR1 DIR2 ..., not both")
        if not args.out:
            raise InputError("--compare needs --out FILE.mp4")
        if args.poster:
            raise InputError("--poster draws one run; it cannot be combined with --compare")
        from ..report.compare import compare_video

        _report(compare_video(args.compare, args.out, settings, ghost=args.ghost))
        return 0
    if args.dir is None:
        raise InputError("give a run directory DIR (or --compare DIR1 DIR2 ...)")
    if args.ghost:
        raise InputError("--ghost needs --compare with an analytic and a MuJoCo run")
    record = video.RunRecord.from_dir(args.dir)
    if args.poster:
        path = video.write_poster(record, args.poster, settings=video.VideoSettings(
            width=round(args.width * 0.75 / 2) * 2, height=round(args.height * 0.75 / 2) * 2, camera=args.camera,
            start=args.start, end=args.end, gl=args.gl, samples=max(args.samples, 4)))
        print(f"wrote {path}")
        if not args.out:
            return 0
    out = args.out or str(Path(args.dir) / "video.mp4")
    _report(video.render_run(record, out, settings))
    return 0
