"""``nnsmc reproduce``: the paper's scenarios on both plants, figures, claims, REPORT.md."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reproduce", help="reproduce the paper's figures and judge its claims", description=__doc__)
    p.add_argument("--out", default="renders/paper", metavar="DIR", help="output directory (default renders/paper)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: min(2, cores))")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..report.reproduce import reproduce

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers = {args.workers} is not allowed: it must be >= 1")
    res = reproduce(args.out, workers=args.workers, progress=not args.no_progress)
    print(f"reproduction: {len(res['records'])} runs in {res['elapsed_s']:.1f} s")
    for c in res["claims"]:
        print(f"  claim {c['id']}: {c['verdict']:13s} {c['claim']}")
    print(f"wrote {args.out}/REPORT.md, claims.json, metrics.json, metrics.md, figures/, runs/")
    return 0
