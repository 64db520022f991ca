"""``nnsmc reproduce``: the paper's scenarios on both plants, figures, claims, REPORT.md and REPORT.html."""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from ..report.sensitivity import N_DESIGNS
from .common import bounded_int
from .render_cmd import add_gl_option


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reproduce", help="reproduce the paper's figures and judge its claims", description=__doc__)
    p.add_argument("--out", default="renders/paper", metavar="DIR", help="output directory (default renders/paper)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: min(2, cores))")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-video", action="store_true", help="skip the videos and the poster")
    p.add_argument("--no-robustness", action="store_true",
                   help="skip the Monte Carlo, swing-up, unmodelled-dynamics and family sections (and their videos)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw (default 0)")
    p.add_argument("--sensitivity", type=bounded_int(0, 1024), default=N_DESIGNS, metavar="N",
                   help=f"judge every claim again on N admissible designs and tunings (default {N_DESIGNS}; 0: skip)")
    p.add_argument("--system", action="append", default=None, metavar="NAME",
                   help="a system of the family section (repeatable; default every one: nnsmc systems lists them); "
                        "the paper's sections are the cart-pendulum's")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an existing output directory")
    add_gl_option(p)
    p.set_defaults(func=main, renders=lambda a: not a.no_video)


def main(args: argparse.Namespace) -> int:
    from ..report.reproduce import reproduce

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers = {args.workers} is not allowed: it must be >= 1")
    if args.seed < 0:
        raise InputError(f"--seed = {args.seed} is not allowed: it must be >= 0")
    from ..systems import get

    family = tuple(dict.fromkeys(get(name).name for name in args.system)) if args.system else None
    res = reproduce(args.out, workers=args.workers, progress=not args.no_progress, overwrite=args.overwrite,
                    videos=not args.no_video, seed=args.seed, robustness=not args.no_robustness, family=family,
                    sensitivity=args.sensitivity)
    print(f"reproduction: {len(res['records'])} runs in {res['elapsed_s']:.1f} s")
    for c in res["claims"]:
        flips = f" (depends on the design: {c['sensitivity']['deciding']['parameter']})" \
            if c["sensitivity"].get("depends_on_the_design") else ""
        print(f"  claim {c['id']}: {c['verdict']:13s} {c['claim']}{flips}")
    print(f"wrote {args.out}/REPORT.md, REPORT.html, claims.json, metrics.json, metrics.md, figures/, runs/"
          + (", videos/, poster.png" if res["videos"] else ""))
    if res["video_error"]:
        print(f"nnsmc: error: videos not written: {res['video_error']}", file=sys.stderr)
        return 1
    return 0
