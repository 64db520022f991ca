"""``nnsmc sweep`` where users are (issue 15, item 4): run's flags, packaged specs by name,
one mass factor, a progress display that moves within a chunk, starts refused that fail at t = 0.

Every test here fails on the code before issue 15: ``--scenario`` and ``--mass-scale``
were unknown options, ``--spec robustness`` was "spec file not found", ``mass_scale``
was not randomisable, progress moved once per chunk, and a θ0 range beyond the success
bound ran (every such run failed at t = 0).
"""

from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from nnsmc.metrics import METRIC_KEYS
from nnsmc.sweep.spec import load_spec

QUICK = ("--workers", "1", "--no-progress")


def _row(out: Path, controller: str, index: int):
    import pandas as pd

    df = pd.read_parquet(out / "results.parquet")
    return df[(df.controller == controller) & (df["index"] == index)].iloc[0]


def _same(row, metrics: dict) -> None:
    for k in METRIC_KEYS:
        v = row[k]
        v = None if v is None or (isinstance(v, float) and math.isnan(v)) else v
        assert metrics[k] == v, k


# --- the flags of nnsmc run ---------------------------------------------------------------
def test_scenario_and_mass_scale_flags_act_as_on_run(run_cli, tmp_path):
    flags = ("--scenario", "matched", "--mass-scale", "1.2")
    status, _, err = run_cli("sweep", "--controller", "smc-sat", "--n", "2", *flags, "--set", "duration=0.3",
                             *QUICK, "--out", tmp_path / "sw")
    assert status == 0, err
    spec = load_spec(tmp_path / "sw" / "spec.toml")
    assert (spec.scenario, spec.run["mass_scale"], spec.base_params.M) == ("matched", 1.2, 24.0)
    # the same spec as the long form, and run 0 (nothing randomised) is nnsmc run with the same flags
    long = load_spec(None, controllers=["smc-sat"], n=2, sets=["scenario=matched", "mass_scale=1.2", "duration=0.3"])
    assert spec.digest() == long.digest()
    status, _, err = run_cli("run", "--controller", "smc-sat", *flags, "--duration", "0.3", "--out", tmp_path / "run")
    assert status == 0, err
    _same(_row(tmp_path / "sw", "smc-sat", 0), json.loads((tmp_path / "run" / "metrics.json").read_text()))


def test_unknown_scenario_is_one_line(run_cli, one_line_error, tmp_path):
    line = one_line_error(*run_cli("sweep", "--controller", "smc-sat", "--scenario", "windy", *QUICK,
                                   "--out", tmp_path / "sw"))
    assert "unknown scenario 'windy'" in line and not (tmp_path / "sw").exists()


# --- packaged specs by name ---------------------------------------------------------------
def test_packaged_spec_by_name_path_and_help(run_cli, one_line_error, tmp_path):
    from nnsmc.sweep.spec import packaged_specs, spec_path

    names = packaged_specs()
    assert "robustness" in names
    by_name = load_spec("robustness", controllers=["smc-sat"])
    by_path = load_spec(Path(__file__).parents[1] / "src/nnsmc/sweep/specs/robustness.toml", controllers=["smc-sat"])
    assert by_name.digest() == by_path.digest() and by_name.randomize.keys() == by_path.randomize.keys()
    for name in names:  # every packaged spec is a valid sweep
        assert load_spec(name).n > 0 and spec_path(name).is_file()
    status, help_text, _ = run_cli("sweep", "--help")
    assert status == 0
    spec_help = re.search(r"--spec NAME\|FILE.toml\s+(.*?)\n  --", help_text, re.S).group(1)
    assert all(n in " ".join(spec_help.split()) for n in names)
    # the CLI runs a packaged spec by name
    status, _, err = run_cli("sweep", "--spec", "robustness", "--controller", "smc-sat", "--n", "2",
                             "--set", "duration=0.2", *QUICK, "--out", tmp_path / "sw")
    assert status == 0, err
    assert load_spec(tmp_path / "sw" / "spec.toml").randomize.keys() == by_name.randomize.keys()
    # an unknown name: one line that lists the packaged names; a missing path keeps its own message
    line = one_line_error(*run_cli("sweep", "--spec", "robustnes", *QUICK, "--out", tmp_path / "x"))
    assert "unknown spec 'robustnes'" in line and all(n in line for n in names)
    line = one_line_error(*run_cli("sweep", "--spec", tmp_path / "missing.toml", *QUICK, "--out", tmp_path / "x"))
    assert "spec file not found" in line


# --- one mass factor ----------------------------------------------------------------------
def test_randomised_mass_scale_moves_M_and_m_together(run_cli, tmp_path):
    spec = load_spec(None, controllers=["smc-sat"], n=6, randomize=["mass_scale=uniform:0.8,1.2"],
                     sets=["duration=0.3"])
    nominal = spec.base_params
    factors = [spec.trial(i).sampled["mass_scale"] for i in range(6)]
    assert len(set(factors)) == 6 and all(0.8 <= f <= 1.2 for f in factors)
    for i, f in enumerate(factors):
        p = spec.trial(i).params
        assert (p.M, p.m, p.J, p.L) == (nominal.M * f, nominal.m * f, nominal.J * f, nominal.L)
    # a sweep's row replays alone: the batched metrics are its row, and the single run's plant has M, m x f
    out = tmp_path / "sw"
    status, _, err = run_cli("sweep", "--controller", "smc-sat", "--n", "6", "--randomize", "mass_scale=uniform:0.8,1.2",
                             "--set", "duration=0.3", *QUICK, "--out", out)
    assert status == 0, err
    row = _row(out, "smc-sat", 4)
    assert row["mass_scale"] == factors[4]
    status, _, err = run_cli("sweep", "--spec", out / "spec.toml", "--controller", "smc-sat", "--index", "4",
                             "--out", tmp_path / "replay")
    assert status == 0, err
    _same(row, json.loads((tmp_path / "replay" / "batch_metrics.json").read_text()))
    _same(row, json.loads((tmp_path / "replay" / "metrics.json").read_text()))
    true = json.loads((tmp_path / "replay" / "config.json").read_text())["true_plant"]
    assert (true["M"], true["m"]) == (nominal.M * factors[4], nominal.m * factors[4])


@pytest.mark.parametrize("args, message", [
    (["--randomize", "mass_scale=uniform:0.8,1.2", "--randomize", "M=uniform:16,24"], "cannot be combined with [randomize] M"),
    (["--randomize", "mass_scale=uniform:0.8,1.2", "--mass-scale", "1.2"], "give the factor once"),
    (["--randomize", "mass_scale=uniform:-0.1,1.2"], "mass_scale must be > 0"),
])
def test_mass_scale_conflicts_are_one_line(run_cli, one_line_error, tmp_path, args, message):
    line = one_line_error(*run_cli("sweep", "--controller", "smc-sat", *args, *QUICK, "--out", tmp_path / "sw"))
    assert message in line and not (tmp_path / "sw").exists()


# --- starts that fail at t = 0 ------------------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--randomize", "theta0=uniform:-0.6,0.6"],
     "the theta0 range [-0.6, 0.6] reaches |theta| = 0.6 rad > success.theta_max = 0.5 rad"),
    (["--randomize", "theta0=normal:0,0.1"], "the theta0 range [-inf, inf]"),
    (["--set", "x0=[0,0,0.7,0]"], "the start's theta0 = 0.7 reaches |theta| = 0.7 rad > success.theta_max = 0.5 rad"),
    (["--set", "success.theta_max=2", "--set", "theta_limit=1", "--randomize", "theta0=uniform:0,1.2"],
     "> theta_limit = 1 rad"),
    (["--set", "rail=1", "--randomize", "y0=uniform:-2,0"], "the y0 range [-2, 0] reaches |y| = 2 m > rail = 1 m"),
])
def test_a_start_that_fails_at_t0_is_refused(run_cli, one_line_error, tmp_path, args, message):
    line = one_line_error(*run_cli("sweep", "--controller", "smc-sat", *args, *QUICK, "--out", tmp_path / "sw"))
    assert message in line and "at t = 0" in line and not (tmp_path / "sw").exists()


def test_a_start_within_the_bounds_runs():
    load_spec(None, controllers=["smc-sat"], randomize=["theta0=uniform:-0.5,0.5"]).check_start()
    load_spec(None, controllers=["smc-sat"], sets=["success.theta_max=0.7"],
              randomize=["theta0=uniform:-0.6,0.6"]).check_start()
    # theta_limit holds stabilising controllers only: the open-loop "none" is judged by success.theta_max alone
    load_spec(None, controllers=["none"], sets=["success.theta_max=2", "theta_limit=1"],
              randomize=["theta0=uniform:0,1.2"]).check_start()


# --- progress -----------------------------------------------------------------------------
def _counts(text: str, total: int) -> list[int]:
    """The trial counts a progress output showed, in order (bar frames or lines)."""
    return [int(n) for n in re.findall(rf"(\d+)/{total}\b", text)]


def test_a_300_trial_sweep_reports_progress_at_least_5_times_in_lines(run_cli, tmp_path):
    # one chunk of 300: before issue 15 the display moved once, when the chunk ended
    status, _, err = run_cli("sweep", "--controller", "smc-sat", "--n", "300", "--set", "duration=0.5",
                             "--workers", "1", "--out", tmp_path / "sw")
    assert status == 0, err
    lines = err.splitlines()
    assert lines[0].startswith("sweep: compiling kernels ...")
    progress = [ln for ln in lines if re.match(r"sweep: \d+/300 trials \(\d+ %\), .* trial/s", ln)]
    assert "\r" not in err and len(progress) == len(lines) - 1  # plain lines, no bar frames
    counts = _counts("\n".join(progress), 300)
    assert counts == sorted(counts) and counts[-1] == 300
    assert len(set(c for c in counts if 0 < c < 300)) >= 5, counts


def test_the_bar_moves_within_a_chunk_and_results_do_not_change(tmp_path):
    from nnsmc.sweep.executors import run_sweep
    from nnsmc.sweep.store import read_results

    spec = load_spec(None, controllers=["smc-sat"], n=300, sets=["duration=2"])
    stream = io.StringIO()
    run_sweep(spec, tmp_path / "bar", workers=1, progress=True, progress_stream=stream, bar=True)
    text = stream.getvalue()
    assert text.startswith("sweep: compiling kernels ...") and "\r" in text  # a tqdm bar redraws its line
    counts = _counts(text, 300)
    assert len(set(c for c in counts if 0 < c < 300)) >= 5, counts
    run_sweep(spec, tmp_path / "quiet", workers=1, progress=False)
    a, _ = read_results(tmp_path / "bar")
    b, _ = read_results(tmp_path / "quiet")
    cols = [c for c in a.columns if c not in ("chunk_wall_s", "worker")]
    assert a[cols].equals(b[cols])  # progress reads a clock between steps, never the arithmetic


def test_worker_processes_report_within_their_chunks(run_cli, tmp_path):
    # two worker processes, two chunks of 150: they report through the sweep's queue
    status, _, err = run_cli("sweep", "--controller", "smc-sat", "--n", "300", "--chunk", "150",
                             "--set", "duration=2", "--workers", "2", "--out", tmp_path / "sw")
    assert status == 0, err
    counts = _counts(err, 300)
    assert counts[-1] == 300 and len(set(c for c in counts if 0 < c < 300)) >= 5, err
    assert not {0, 150} >= set(c for c in counts if c < 300)  # counts between chunk ends


def test_progress_reports_do_not_change_a_trial(monkeypatch):
    from nnsmc.sweep import engine

    spec = load_spec(None, controllers=["nnsmc"], n=8, sets=["duration=0.5", "scenario=unmatched"],
                     randomize=["M=uniform:16,24", "theta0=uniform:-0.3,0.3"])
    trials = [spec.trial(i) for i in range(8)]
    seen: list[float] = []
    monkeypatch.setattr(engine, "REPORT_EVERY_S", 0.0)  # report at every step
    with_report = engine.run_trials(spec, "nnsmc", trials, report=seen.append)
    assert with_report == engine.run_trials(spec, "nnsmc", trials)
    # a report per step: step 0 runs in Python (below the ticker's first due step), then one-step
    # compiled stretches, each reported at the step it reached (2, 3, ..., n_steps - 1), and the end
    assert len(seen) >= spec.n_steps - 1 and seen == sorted(seen) and seen[-1] == 8


def test_mujoco_threads_report_progress(monkeypatch):
    from nnsmc.sweep import engine

    spec = load_spec(None, controllers=["smc-sat"], plant="mujoco", n=4, sets=["duration=0.6"],
                     randomize=["M=uniform:16,24"])
    trials = [spec.trial(i) for i in range(4)]
    seen: list[float] = []
    monkeypatch.setattr(engine, "REPORT_EVERY_S", 0.0)
    with_report = engine.run_trials(spec, "smc-sat", trials, nthread=2, report=seen.append)  # 2 groups, 2 threads
    assert with_report == engine.run_trials(spec, "smc-sat", trials, nthread=1)
    assert len(seen) >= 3 and seen == sorted(seen) and seen[-1] == 4 and 0 < seen[0] < 4


def test_the_display_falls_back_to_lines_without_a_terminal_width():
    import fcntl
    import os
    import struct
    import termios

    from nnsmc.sweep.progress import SweepProgress, terminal_width

    assert terminal_width(io.StringIO()) == 0
    master, slave = os.openpty()
    try:
        with open(slave, "w", closefd=False) as tty:
            fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 0, 0, 0, 0))
            assert terminal_width(tty) == 0  # a terminal that reports no width
            assert SweepProgress(10, 0, 100, stream=tty).bar is None
            fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
            assert terminal_width(tty) == 100
            shown = SweepProgress(10, 0, 100, stream=tty)
            assert shown.bar is not None
            shown.close()
    finally:
        os.close(master)
        os.close(slave)
    lines = io.StringIO()
    shown = SweepProgress(10, 0, 100, stream=lines)
    for done in np.linspace(0.5, 5, 10):
        shown.chunk("smc-sat", 0, float(done))
    shown.chunk_done("smc-sat", 0, 10)
    shown.close()
    text = lines.getvalue()
    counts = _counts(text, 10)
    assert len(counts) == text.count("\n") >= 5 and counts == sorted(counts) and "\r" not in text
