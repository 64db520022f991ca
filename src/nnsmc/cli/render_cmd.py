"""``nnsmc render``: headless video (MP4, WebM or GIF) and PNG poster of recorded runs.

    nnsmc render DIR [--out FILE.mp4|.webm|.gif] [--poster FILE.png] [--width 640] [--height 480]
                     [--fps 30] [--camera wide|free|track|NAME] [--start S] [--end S]
                     [--samples 0|2|4|8] [--no-shadows] [--gl osmesa|egl] [--workers N] [--overwrite]
    nnsmc render --compare DIR1 DIR2 ... [--out FILE.mp4|.webm|.gif] [--poster FILE.png] [--ghost]

A frame shows the recorded state at its time, seen by the fixed camera ``wide``
that frames the whole run (the cart's path, the pole's swing and the target):
the target marker, an arrow proportional to the force and a caption (time,
controller, scenario, plant, y, yd, y - yd, theta, u).  The video's format
follows the suffix of --out: .mp4 (H.264), .webm (VP9) or .gif.  The poster
shows the moments that tell the run's story: the start, the largest |theta|,
the largest |u| and the time it settled (metrics.json's settling_time_y:
|y - yd| within 2 % of |yd| from then on), each labelled, under a title.
--samples is the multisample anti-aliasing of the frames: 0 (off, the
default for videos: 1.7x faster on a CPU renderer), 2, 4 or 8 samples a
pixel; the poster uses at least 4.  --no-shadows leaves out the sun's
shadows (about 2x faster on a CPU renderer).  The GL backend is OSMesa unless
``--gl egl``, ``MUJOCO_GL`` or a missing libOSMesa says otherwise
(nnsmc.report.gl).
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
    g.add_argument("--camera", default=CAMERA, help=f"'wide' (fixed, frames the whole run: the cart's path, the pole's swing and the target), 'free' (follows the cart) or a camera of the model ('track' follows the cart); default {CAMERA}")
    g.add_argument("--start", type=float, default=None, metavar="S", help="first simulated time shown [s] (default: start of the run)")
    g.add_argument("--end", type=float, default=None, metavar="S", help="last simulated time shown [s] (default: end of the run)")
    g.add_argument("--samples", type=int, default=SAMPLES, choices=(0, 2, 4, 8),
                   help=f"multisample anti-aliasing, samples a pixel: 0 (off), 2, 4 or 8 (default {SAMPLES}: off, "
                        "1.7x faster on a CPU renderer; a poster uses at least 4)")
    g.add_argument("--no-shadows", dest="shadows", action="store_false",
                   help="leave out the sun's shadows (about 2x faster on a CPU renderer; default: drawn)")
    g.add_argument("--workers", type=bounded_int(1, 256), default=default_workers(),
                   help=f"render processes (default min(2, cores) = {default_workers()})")
    add_gl_option(g)


def settings_from_args(args: argparse.Namespace):
    from ..report.video import VideoSettings

    return VideoSettings(width=args.width, height=args.height, fps=args.fps, camera=args.camera,
                         start=args.start, end=args.end, workers=args.workers, gl=args.gl, samples=args.samples,
                         shadows=args.shadows)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("render", help="video (MP4, WebM, GIF) or PNG poster of recorded runs (headless)", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", nargs="?", metavar="DIR", help="run directory written by nnsmc run")
    p.add_argument("--out", metavar="FILE.mp4", help="video file; its suffix is the format: .mp4 (H.264), .webm (VP9) "
                   "or .gif (default DIR/video.mp4; with --compare, --out or --poster is required)")
    p.add_argument("--poster", metavar="FILE.png", help="also (or, without --out, only) write a PNG of the run's moments "
                   "(start, largest |theta|, largest |u|, settled) under a title; tiles 3/4 of --width x --height; "
                   "with --compare, one row of all runs per moment")
    p.add_argument("--compare", nargs="+", metavar="DIR", help="side-by-side video (or poster) of several run directories")
    p.add_argument("--system", default=None, metavar="NAME",
                   help="the runs' system (nnsmc systems); default: each run's config.json says it (runs written "
                        "before the family are the cart-pendulum's); a run of another system is refused")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out or --poster file")
    p.add_argument("--ghost", action="store_true",
                   help="with --compare: draw the analytic run as a translucent ghost over the other run(s)")
    add_video_options(p)
    p.set_defaults(func=main, renders=lambda a: True)


def _report(info: dict) -> None:
    print(f"wrote {info['path']} ({info['frames']} frames, {info['width']}x{info['height']}, "
          f"{info['fps']:g} fps, {info['seconds']:.2f} s of video) in {info['wall']:.1f} s")


def _poster_settings(args: argparse.Namespace):
    """The poster's tiles: 3/4 of the video's size (even), at least 4 samples a pixel."""
    from ..report.video import VideoSettings

    return VideoSettings(width=round(args.width * 0.75 / 2) * 2, height=round(args.height * 0.75 / 2) * 2,
                         camera=args.camera, start=args.start, end=args.end, gl=args.gl, samples=max(args.samples, 4),
                         shadows=args.shadows)


def main(args: argparse.Namespace) -> int:
    from ..report import video

    settings = settings_from_args(args)
    settings.check()
    if args.compare:
        if args.dir is not None:
            raise InputError("give either DIR or --compare DIR1 DIR2 ..., not both")
        if not args.out and not args.poster:
            raise InputError("--compare needs --out FILE.mp4 (or .webm, .gif) or --poster FILE.png")
    elif args.dir is None:
        raise InputError("give a run directory DIR (or --compare DIR1 DIR2 ...)")
    elif args.ghost:
        raise InputError("--ghost needs --compare with an analytic and a MuJoCo run")
    records = [video.RunRecord.from_dir(d) for d in (args.compare or [args.dir])]
    if args.system is not None:
        from ..systems import get

        want = get(args.system).name
        for r in records:
            if r.system != want:
                raise InputError(f"{r.source}: the run is of the {r.system}, not the {want} (--system)")
    out = args.out or (None if args.poster or args.compare else str(Path(args.dir) / "video.mp4"))
    if out is not None:
        video.preflight(out)  # the suffix (.mp4, .webm, .gif) and its encoder, before any rendering
    if args.poster and Path(args.poster).suffix.lower() != ".png":
        raise InputError(f"{args.poster}: the poster's file name must end in .png")
    for path in (out, args.poster):
        if path is not None:
            outputs.refuse_existing(path, args.overwrite)
    if out is not None and args.poster:  # the video's frames exist before the poster is written (exit 2 leaves no file)
        video.make_job(records, settings)
    if args.compare:
        from ..report.compare import compare_video, panel_titles, split_ghost

        if args.poster:
            shown, ghost = split_ghost(records) if args.ghost else (records, None)
            path = video.write_poster(shown, args.poster, settings=_poster_settings(args),
                                      titles=panel_titles(shown), ghost=ghost)
            print(f"wrote {path}")
        if out is not None:
            _report(compare_video(args.compare, out, settings, ghost=args.ghost))
        return 0
    if args.poster:
        print(f"wrote {video.write_poster(records[0], args.poster, settings=_poster_settings(args))}")
    if out is not None:
        _report(video.render_run(records[0], out, settings))
    return 0
