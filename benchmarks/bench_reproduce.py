"""Wall time of ``nnsmc reproduce`` on this machine (issue 12 target: at most 75 s on 2 cores).

Measured side by side in one run: the full reproduction (runs, figures, the sensitivity family,
Monte Carlo, swing-up, friction and family sections, videos), the run matrix with figures and the
sensitivity family (``--no-video --no-robustness``) and the bare run matrix with figures only
(``--sensitivity 0`` too), so the cost of each part is a difference.  ``--rounds N`` (default 3)
repeats the three, interleaved; the table gives each one's median and range, and the goal is
judged on the full reproduction's median (this shared machine's speed drifts by several per cent
within minutes).

    python benchmarks/bench_reproduce.py [--rounds N] [--write]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import cpu_model

ROOT = Path(__file__).resolve().parents[1]
MARK = ("<!-- bench_reproduce:start -->", "<!-- bench_reproduce:end -->")


def timed(args: list[str]) -> float:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "nnsmc", "reproduce", "--no-progress", "--out", str(Path(d) / "r"), *args],
                       check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=3, help="repetitions of the three commands, interleaved (default 3)")
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    runs: dict[str, list[float]] = {"bare": [], "sens": [], "full": []}
    for _ in range(max(1, a.rounds)):
        runs["bare"].append(timed(["--no-video", "--no-robustness", "--sensitivity", "0"]))
        runs["sens"].append(timed(["--no-video", "--no-robustness"]))
        runs["full"].append(timed([]))
    load1 = os.getloadavg()[0]
    bare, sens, full = (statistics.median(runs[k]) for k in ("bare", "sens", "full"))

    def cell(k: str) -> str:
        return f"{statistics.median(runs[k]):.1f} | {min(runs[k]):.1f} - {max(runs[k]):.1f}"

    cpu = cpu_model()
    text = "\n".join([
        MARK[0], "## Reproduction (`benchmarks/bench_reproduce.py`)", "",
        f"{time.strftime('%Y-%m-%d')}, {cpu}, {os.cpu_count()} cores, 1-minute load {load0:.2f} before, {load1:.2f} after; "
        f"{len(runs['full'])} interleaved rounds.", "",
        "| command | wall [s], median | min - max | goal |", "|---|---:|---:|---|",
        f"| `nnsmc reproduce --no-video --no-robustness --sensitivity 0` (the run matrix, figures, claims, report) | {cell('bare')} | |",
        f"| `nnsmc reproduce --no-video --no-robustness` (plus the sensitivity family: 32 designs, 896 analytic runs) | {cell('sens')} | |",
        f"| `nnsmc reproduce` (plus Monte Carlo, swing-up, friction and family sections and all videos) | {cell('full')} | "
        f"<= 75 s (issue 12, on the median): {'met' if full <= 75 else 'NOT met'} |",
        f"| ratio full / bare (medians) | {full / bare:.2f} | | |", MARK[1]])
    print(text)
    if a.write:
        path = ROOT / "BENCHMARKS.md"
        old = path.read_text()
        if MARK[0] in old:
            new = re.sub(re.escape(MARK[0]) + ".*?" + re.escape(MARK[1]), lambda _: text, old, flags=re.S)
        else:
            new = old.rstrip() + "\n\n" + text + "\n"
        path.write_text(new)


if __name__ == "__main__":
    main()
