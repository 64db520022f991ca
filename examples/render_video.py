"""Video: one run on the MuJoCo twin, rendered headless to a small MP4.

Runs a controller (default IANSMC, matched scenario, 20 % heavier plant) on the
MuJoCo plant for a few seconds with :func:`nnsmc.run`, writes the run's files
(``trajectory.csv``, ``metrics.json``, ``config.json``) as ``nnsmc run`` does and
renders ``video.mp4`` from the recorded states with :mod:`nnsmc.report.video`
(H.264, software OpenGL: no display needed).

Writes into ``--out`` (default ``renders/examples/video``).

    python examples/render_video.py [--out DIR] [--controller NAME] [--scenario S] [--duration T]
                                    [--width W] [--height H] [--fps F] [--overwrite]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nnsmc.report import gl

# MuJoCo reads MUJOCO_GL once, at its import: choose the backend before anything imports it
# (OSMesa unless MUJOCO_GL is set; EGL if libOSMesa is missing).  nnsmc imports mujoco lazily.
gl.select_backend()

import nnsmc  # noqa: E402
from nnsmc import outputs  # noqa: E402
from nnsmc.errors import InputError, NnsmcError  # noqa: E402
from nnsmc.report import video  # noqa: E402

DEFAULT_OUT = Path("renders") / "examples" / "video"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    parser.add_argument("--controller", default="iansmc", help="controller name (default iansmc)")
    parser.add_argument("--scenario", default="matched", help="none, matched or unmatched (default matched)")
    # chosen: long enough to see the cart start, the pole's correction and most of the travel to yd = 2 m
    parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds (default 4)")
    # chosen: small (a quarter of the 640x480 default) so that the example renders in seconds on a CPU
    parser.add_argument("--width", type=int, default=320, help="pixels, even (default 320)")
    parser.add_argument("--height", type=int, default=240, help="pixels, even (default 240)")
    parser.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    parser.add_argument("--overwrite", action="store_true", help="replace the files of an earlier run in --out")
    args = parser.parse_args(argv)

    cfg = nnsmc.resolve(plant="mujoco", controller=args.controller, scenario=args.scenario,
                        run_values={"duration": args.duration, "mass_scale": 1.2})
    # one process: a few dozen small frames render faster here than worker processes start
    settings = video.VideoSettings(width=args.width, height=args.height, fps=args.fps, workers=1)
    settings.check()  # bad sizes fail before the run
    out = outputs.prepare_dir(args.out, overwrite=args.overwrite)
    result = nnsmc.run(cfg)
    outputs.write_run(out, result)
    info = video.render_run(video.RunRecord.from_result(result), out / "video.mp4", settings)
    outputs.note_written(out, out / "video.mp4")

    m = result.metrics
    print(f"{args.controller} on the MuJoCo twin, {args.scenario}, {args.duration:g} s: "
          f"{'diverged (' + str(m['reason']) + ')' if m['diverged'] else 'stayed up'}, max |theta| "
          f"{m['theta_max']:.3f} rad, |y - yd| at the end {m['y_err_final']:.3f} m")
    print(f"wrote {info['path']} ({info['frames']} frames, {info['width']}x{info['height']}, "
          f"{info['fps']:g} fps) in {info['wall']:.1f} s, and the run's files in {out}/")
    return 1 if m["diverged"] else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except NnsmcError as exc:
        print(f"render_video.py: error: {exc}", file=sys.stderr)
        sys.exit(2 if isinstance(exc, InputError) else 1)
