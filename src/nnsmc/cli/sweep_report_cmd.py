"""``nnsmc sweep-report``: REPORT.md and plots of a sweep directory."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep-report", help="report of a sweep: success rates, distributions, worst runs", description=__doc__)
    p.add_argument("dir", metavar="DIR", help="the --out directory of nnsmc sweep")
    p.add_argument("--worst", type=int, default=5, metavar="K", help="worst runs listed per controller (default 5)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..sweep.report import write_report

    res = write_report(args.dir, worst=args.worst)
    print(f"wrote {res['report']} and {len(res['figures'])} figures in {res['figures_dir']}")
    return 0
