"""``nnsmc crosscheck``: analytic model against the MuJoCo twin."""

from __future__ import annotations

import argparse

from .. import outputs
from ..crosscheck import crosscheck, markdown


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("crosscheck", help="compare the analytic model and the MuJoCo twin", description=__doc__)
    p.add_argument("--out", default="renders/crosscheck", metavar="DIR", help="output directory (default renders/crosscheck)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from pathlib import Path

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = crosscheck(seed=args.seed, progress=lambda name: print(f"  checked: {name}", flush=True))
    outputs.write_json(out / "crosscheck.json", report)
    text = markdown(report)
    outputs.write_atomic(out / "crosscheck.md", text)
    print(text)
    print(f"wrote {out}/crosscheck.json and crosscheck.md")
    return 0 if report["passed"] else 1
