"""Monte Carlo study: IANSMC against NNSMC on plants far from the nominal one.

Each of the two controllers runs ``--n`` times (default 150) on the analytic
plant, with the paper's unmatched scenario; every run draws its own *true*
cart and bob masses (log-uniform, a quarter to four times the nominal 20 kg
and 1.8 kg), start angle and disturbance phase, while the controllers keep the
paper's nominal plant.  Run ``i`` draws the same plant for both controllers, so
the comparison is paired.  The sweep is nnsmc's own (the Python API of
``nnsmc sweep``: :func:`nnsmc.sweep.build_spec` and
:func:`nnsmc.sweep.executors.run_sweep`), batched and compiled: the 300
runs of 20 s took 27 s here (15 s of CPU, on a shared 2-core machine).

Writes into ``--out`` (default ``renders/examples/monte_carlo``):

* ``sweep/``: the sweep (``results.parquet``, one row per run; ``spec.toml``);
* ``success_rate.png``: success rate per controller with its Wilson 95 % interval;
* ``success_vs_M.png``: success rate and late error against the true cart mass;
* ``summary.json``: the numbers printed.

    python examples/monte_carlo.py [--out DIR] [--n N] [--seed S] [--workers W] [--overwrite]
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

from nnsmc import outputs
from nnsmc.errors import InputError, NnsmcError
from nnsmc.sweep import SweepSpec, build_spec
from nnsmc.sweep.executors import run_sweep
from nnsmc.sweep.report import plot_parameter, plot_success, summary_table
from nnsmc.sweep.store import MANIFEST, read_results

CONTROLLERS = ["iansmc", "nnsmc"]
DEFAULT_OUT = Path("renders") / "examples" / "monte_carlo"


def study(n: int, seed: int) -> SweepSpec:
    """The sweep, as the data a TOML spec would hold (docs/sweeps.md)."""
    return build_spec({
        "controllers": CONTROLLERS, "n": n, "seed": seed, "plant": "analytic",
        "scenario": "unmatched",  # all of the paper's disturbances (section 6)
        "duration": 20.0,  # s, the paper's
        "randomize": {
            # chosen: 1/4x to 4x the nominal masses, wide enough that the two laws differ (at 20 % both succeed always)
            "M": {"dist": "loguniform", "low": 5.0, "high": 80.0},
            "m": {"dist": "loguniform", "low": 0.45, "high": 7.2},
            "theta0": {"dist": "uniform", "low": -0.3, "high": 0.3},  # rad, as the reproduction's robustness sweep
            "d2_phase": {"dist": "uniform", "low": 0.0, "high": 2 * math.pi},
        },
    })


def paired(df) -> dict[str, int]:
    """How many plants each controller alone succeeded on (the same ``index`` is the same plant)."""
    ok = df.pivot(index="index", columns="controller", values="success").astype(bool)
    a, b = (ok[c] for c in CONTROLLERS)
    return {"both": int((a & b).sum()), f"only {CONTROLLERS[0]}": int((a & ~b).sum()),
            f"only {CONTROLLERS[1]}": int((~a & b).sum()), "neither": int((~a & ~b).sum())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    parser.add_argument("--n", type=int, default=150, help="runs per controller (default 150)")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed (default 0)")
    # chosen: one process; at this size starting workers (and loading numba's cache in each) costs what it saves
    parser.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    parser.add_argument("--overwrite", action="store_true", help="replace the results of an earlier run in --out")
    args = parser.parse_args(argv)
    if args.workers < 1:
        raise InputError(f"--workers {args.workers} is not allowed: it must be at least 1")

    spec = study(args.n, args.seed)  # a bad --n or --seed fails here, before anything is written
    out = outputs.prepare_dir(args.out, overwrite=args.overwrite)
    sweep_dir = out / "sweep"
    if (sweep_dir / MANIFEST).is_file():  # only with --overwrite (prepare_dir refused a non-empty --out)
        shutil.rmtree(sweep_dir)
    summary = run_sweep(spec, sweep_dir, workers=args.workers, progress=False)
    df, _ = read_results(sweep_dir)
    rows = summary_table(df, spec)

    figures = [plot_success(out / "success_rate.png", rows,
                            f"Success over {spec.n} plants with masses 1/4x-4x nominal (unmatched scenario)"),
               plot_parameter(out / "success_vs_M.png", df, spec, "M")]
    result = {"runs": summary.runs, "seconds": summary.elapsed_s, "success": spec.success,
              "controllers": rows, "paired": paired(df)}
    outputs.write_json(out / "summary.json", result)
    outputs.note_written(out, out / "summary.json", *figures)

    print(f"{summary.runs} runs in {summary.elapsed_s:.1f} s; success = not diverged, late max |y - yd| <= "
          f"{spec.success['y_err_late_max']:g} m and max |theta| <= {spec.success['theta_max']:g} rad")
    for r in rows:
        print(f"  {r['controller']:>7}: {r['successes']:>4}/{r['runs']} = {100 * r['rate']:5.1f} %  "
              f"(Wilson 95 %: {100 * r['low']:.1f}-{100 * r['high']:.1f} %), {r['diverged']} diverged")
    print("  same plants: " + ", ".join(f"{k} {v}" for k, v in result["paired"].items()))
    print(f"wrote {out}/summary.json, {figures[0].name}, {figures[1].name} and {sweep_dir}/")
    return 0


if __name__ == "__main__":  # the guard the sweep's worker processes (spawn) need
    try:
        sys.exit(main())
    except NnsmcError as exc:
        print(f"monte_carlo.py: error: {exc}", file=sys.stderr)
        sys.exit(2 if isinstance(exc, InputError) else 1)
