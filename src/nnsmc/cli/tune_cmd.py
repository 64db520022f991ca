"""``nnsmc tune``: the one tuning procedure (docs/fairness.md) for a controller's adaptive part."""

from __future__ import annotations

import argparse
import sys

from .. import outputs
from .common import SEED, bounded_int


def add_parser(sub: argparse._SubParsersAction) -> None:
    from ..tuning import BUDGET

    p = sub.add_parser("tune", help="tune a controller's adaptive part by the documented procedure", description=__doc__)
    p.add_argument("--controller", required=True, metavar="NAME", help="a controller that declares TUNE (iansmc, nnsmc, plugins)")
    p.add_argument("--budget", type=bounded_int(15, 10**6), default=BUDGET,
                   help=f"objective evaluations (default {BUDGET}, the packaged values' budget)")
    p.add_argument("--seed", type=SEED, default=0, help="seed of the first population and of the search (default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (tuned.toml, tune.json, tune.png)")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an existing output directory")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def figure(result):
    """Best objective so far against evaluations, with the untuned (FAIR) design's value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    j = np.array([h[1] for h in result.history])
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.plot(np.arange(1, len(j) + 1), np.minimum.accumulate(j), label="best so far")
    ax.axhline(result.fair_objective, color="0.4", ls="--", label="before tuning (FAIR values, default network)")
    ax.set_xlabel("objective evaluations [runs]")
    ax.set_ylabel("IAE_y + IAE_theta [m s + rad s]")
    ax.set_title(f"nnsmc tune --controller {result.controller} (budget {result.budget}, seed {result.seed})")
    ax.legend()
    return fig


def main(args: argparse.Namespace) -> int:
    from ..controllers import controller_class
    from ..tuning import tunables, toml_text, tune

    tunables(controller_class(args.controller))  # an unknown or untunable controller: before any file exists
    out = outputs.prepare_dir(args.out, overwrite=args.overwrite)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=args.budget, desc=f"tune {args.controller}", unit="run", file=sys.stderr, mininterval=1.0)

    def progress(n: int, best: float) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix(best=f"{best:.4g}", refresh=False)

    try:
        result = tune(args.controller, budget=args.budget, seed=args.seed, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    outputs.write_atomic(out / "tuned.toml", toml_text([result]))
    outputs.write_json(out / "tune.json", result.as_json())
    outputs.write_figure(figure(result), out / "tune.png")
    outputs.note_written(out, out / "tuned.toml", out / "tune.json", out / "tune.png")
    shown = ", ".join(f"{k} = {v:.4g}" for k, v in result.values.items())
    print(f"{args.controller}: objective {result.objective:.4g} after {result.evaluations} runs "
          f"(before tuning {result.fair_objective:.4g}): {shown}")
    print(f"  wrote {out}/tuned.toml, tune.json, tune.png")
    return 0
