"""Monte Carlo sweeps (issue 5): spec and seeding, batched engine vs single runs, executors, resume.

Tolerances (docs/sweeps.md): the batched analytic engine follows the scalar
arithmetic, so its metrics equal a single run's to 1e-12 relative (measured
<= 4e-14; what remains is the order of summation of the integrals and of the
networks' dot products).  The MuJoCo batch is the same MuJoCo code as a single
run, with or without the scenario's disturbances (one compiled callback at the
same RK4 stage times): its trajectories are a single run's bit for bit, and its
metrics agree to 1e-9 relative (what remains is the metrics' summation order).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from nnsmc import metrics
from nnsmc.config import resolve
from nnsmc.errors import InputError
from nnsmc.metrics import METRIC_KEYS
from nnsmc.sweep.batch_controllers import compiled_law_of, make_batch_controller
from nnsmc.plants.analytic import BatchAnalyticPlant
from nnsmc.sweep.engine import run_trials
from nnsmc.sweep.engine import single_trial
from nnsmc.sweep.replay import max_relative_difference
from nnsmc.sweep.report import wilson
from nnsmc.sweep.spec import load_spec, param_rng, run_seed
from nnsmc.metrics import Accumulators, late_start_row

ALL = ("smc", "smc-sat", "iansmc", "nnsmc", "lqr", "stsmc")
RANDOM = ['randomize.M={dist="uniform",low=16.0,high=24.0}', 'randomize.m={dist="uniform",low=1.44,high=2.16}',
          'randomize.L={dist="uniform",low=0.27,high=0.33}', 'randomize.theta0={dist="uniform",low=-0.3,high=0.3}',
          'randomize.d2_phase={dist="uniform",low=0.0,high=6.283185307179586}']
SPEC_TOML = """
n = 12
seed = 7
controllers = ["smc-sat", "nnsmc"]
scenario = "unmatched"
duration = 1.0
chunk = 4
[randomize]
M = { dist = "uniform", low = 16.0, high = 24.0 }
theta0 = { dist = "normal", mean = 0.0, std = 0.1, low = -0.3, high = 0.3 }
d2_phase = { dist = "uniform", low = 0.0, high = 6.283185307179586 }
"""


def spec_file(tmp_path: Path, text: str = SPEC_TOML) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def table(out: Path):
    """results.parquet without the timing columns, as an Arrow table."""
    import pyarrow.parquet as pq

    t = pq.read_table(out / "results.parquet")
    return t.drop_columns(["chunk_wall_s", "worker"])


# --- spec and seeding -----------------------------------------------------------------
def test_toml_and_command_line_give_the_same_spec(tmp_path):
    a = load_spec(spec_file(tmp_path))
    b = load_spec(None, controllers=["smc-sat", "nnsmc"], n="12", seed="7", chunk="4",
                  sets=["scenario=unmatched", "duration=1.0"],
                  randomize=["M=uniform:16,24", "theta0=normal:0,0.1,-0.3,0.3", f"d2_phase=uniform:0,{2 * math.pi!r}"])
    assert a.digest() == b.digest()
    # the resolved TOML the sweep writes loads back to the same spec
    again = spec_file(tmp_path, a.to_toml())
    assert load_spec(again).digest() == a.digest()


def test_each_run_and_parameter_has_its_own_stream():
    s1 = load_spec(None, controllers=["smc-sat"], n=50, seed=3, randomize=["M=uniform:16,24"])
    s2 = load_spec(None, controllers=["smc-sat", "lqr"], n=20, seed=3, randomize=["M=uniform:16,24", "L=loguniform:0.27,0.33"])
    # the same run draws the same M whatever the sweep's size, controllers or other parameters
    assert [s1.sample(i)["M"] for i in range(20)] == [s2.sample(i)["M"] for i in range(20)]
    expected = param_rng(3, 5, "M").uniform(16.0, 24.0)
    assert s1.sample(5)["M"] == expected
    assert s1.trial(5).seed == run_seed(3, 5) == int(np.random.SeedSequence(3, spawn_key=(5,)).generate_state(1, np.uint64)[0])
    assert len({s1.sample(i)["M"] for i in range(50)}) == 50
    assert all(0.27 <= s2.sample(i)["L"] <= 0.33 for i in range(20))


def test_grid_choice_and_truncated_normal():
    s = load_spec(None, controllers=["smc-sat"], n=12, sets=['randomize.L={dist="grid",values=[0.27,0.3,0.33]}',
                                                             'randomize.M={dist="grid",low=16.0,high=24.0,num=2}'],
                  randomize=["d1=choice:0,0.2", "theta0=normal:0,1,-0.1,0.2"])
    pts = [(s.sample(i)["M"], s.sample(i)["L"]) for i in range(12)]
    assert pts[:6] == [(16.0, 0.27), (16.0, 0.3), (16.0, 0.33), (24.0, 0.27), (24.0, 0.3), (24.0, 0.33)]
    assert pts[6:] == pts[:6]  # index mod the grid's size
    assert {s.sample(i)["d1"] for i in range(12)} <= {0.0, 0.2}
    assert all(-0.1 <= s.sample(i)["theta0"] <= 0.2 for i in range(12))
    tr = s.trial(4)
    assert tr.x0[2] == s.sample(4)["theta0"] and (tr.params.M, tr.params.L) == (24.0, 0.3)


@pytest.mark.parametrize("args, message", [
    (["--randomize", "Q=uniform:1,2"], "unknown parameter 'Q'"),
    (["--randomize", "M=uniform:24,16"], "empty range"),
    (["--randomize", "L=uniform:0.3,0.3"], "empty range"),
    (["--randomize", "M=uniform:-2,24"], "must be > 0"),
    (["--randomize", "m=normal:1.8,0.2"], "must be > 0"),
    (["--n", "0"], "n = 0"),
    (["--n", "-5"], "n = -5"),
    (["--set", 'randomize.M={dist="beta",a=1}'], "unknown distribution 'beta'"),
    (["--randomize", "M=weibull:1,2"], "unknown distribution 'weibull'"),
    (["--controller", "pid"], "unknown controller 'pid'"),
    (["--scheduler", "tcp://127.0.0.1:1"], "cannot reach the Dask scheduler"),
    (["--workers", "0"], "--workers = 0"),
    (["--set", "randomize.M={dist=\"uniform\",lo=1,high=2}"], "unknown key(s) lo"),
])
def test_bad_specs_fail_at_once_before_any_work(run_cli, one_line_error, tmp_path, args, message):
    out = tmp_path / "out"
    if "--controller" not in args:
        args = ["--controller", "smc-sat", *args]
    t0 = time.monotonic()
    status, o, e = run_cli("sweep", *args, "--out", out)
    line = one_line_error(status, o, e)
    assert message in line
    assert time.monotonic() - t0 < 5.0
    assert not out.exists()  # nothing was started


def test_restart_with_other_arguments_is_refused(run_cli, one_line_error, tmp_path):
    spec = spec_file(tmp_path)
    out = tmp_path / "out"
    assert run_cli("sweep", "--spec", spec, "--workers", "1", "--no-progress", "--set", "duration=0.2", "--out", out)[0] == 0
    line = one_line_error(*run_cli("sweep", "--spec", spec, "--workers", "1", "--no-progress", "--set", "duration=0.3",
                                   "--out", out))
    assert "holds another sweep" in line and "duration" in line


# --- streaming metrics ----------------------------------------------------------------
@pytest.mark.parametrize("rows, total", [(0, 50), (1, 50), (2, 50), (3, 50), (37, 50), (51, 50)])
def test_streaming_metrics_equal_metrics_compute(rows, total):
    rng = np.random.default_rng(rows)
    dt, yd = 0.01, 2.0
    n = 3
    ys, ths, us = rng.normal(2.0, 0.1, (total + 1, n)), rng.normal(0, 0.2, (total + 1, n)), rng.normal(0, 5, (total + 1, n))
    last = min(rows, total + 1)
    acc = Accumulators(np.full(n, late_start_row(last, dt)), yd)
    for k in range(last):
        acc.confirm(ys[k], ths[k], us[k])
    diverged = last < total + 1
    got = acc.finish(np.arange(n), dt, diverged)
    for j in range(n):
        t = np.arange(total + 1) * dt
        x = np.stack([ys[:, j], np.zeros(total + 1), ths[:, j], np.zeros(total + 1)], axis=1)
        u = us[:, j].copy()
        if diverged:
            x[last:], u[last:] = np.nan, np.nan
        want = metrics.compute(t[: last + 1] if diverged else t, x[: last + 1] if diverged else x,
                               u[: last + 1] if diverged else u, yd, dt, diverged, None)
        for k, v in got[j].items():
            if v is None or want[k] is None:
                assert v == want[k], k
            else:
                assert v == pytest.approx(want[k], rel=1e-12, abs=1e-15), k


# --- the batched engine against single runs -------------------------------------------
def _random_spec(plant: str, scenario: str, duration: float, controllers=ALL, n: int = 4):
    return load_spec(None, controllers=list(controllers), plant=plant, n=n, seed=11,
                     sets=[f"scenario={scenario}", f"duration={duration}", *RANDOM])


def _assert_close(batch: dict, single: dict, rtol: float) -> None:
    for k in METRIC_KEYS:
        a, b = batch[k], single[k]
        if isinstance(a, float) and isinstance(b, float):
            assert a == pytest.approx(b, rel=rtol, abs=1e-12), k
        else:
            assert a == b, k
    assert batch["reason"] == single["reason"]


@pytest.mark.parametrize("controller", ALL)
def test_analytic_batch_equals_single_runs(controller):
    # one plant step, one law, one set of metric accumulators: a sweep trial is its single run, bit for bit
    spec = _random_spec("analytic", "unmatched", 3.0, (controller,))
    trials = [spec.trial(i) for i in range(spec.n)]
    for tr, b in zip(trials, run_trials(spec, controller, trials)):
        single = single_trial(spec, controller, tr).metrics
        assert {k: b[k] for k in METRIC_KEYS} == {k: single[k] for k in METRIC_KEYS}
        assert b["reason"] == single["reason"]


def _batch_rows(plant, ctrl, steps: int, dt: float) -> np.ndarray:
    """The states of ``steps`` steps of a batched closed loop, (steps, N, 4)."""
    rows = []
    for k in range(steps):
        x = plant.state()
        rows.append(np.stack(x, axis=1))
        plant.step(ctrl(k * dt, *x), k)
    return np.array(rows)


def test_analytic_batch_steps_bit_for_bit_like_the_scalar_plant():
    # smc-sat has no dot product: the batched step is the scalar arithmetic, to the last bit
    spec = _random_spec("analytic", "unmatched", 0.5, ("smc-sat",), n=3)
    trials = [spec.trial(i) for i in range(3)]
    plant = BatchAnalyticPlant([t.params for t in trials], [t.scenario for t in trials],
                               np.array([t.x0 for t in trials]), spec.run["dt"])
    rows = _batch_rows(plant, make_batch_controller(spec.configs["smc-sat"], 3), 500, spec.run["dt"])
    for j, tr in enumerate(trials):
        assert np.array_equal(rows[:, j, :], single_trial(spec, "smc-sat", tr).x[:500])


def test_sine_and_cosine_of_the_kernels_are_those_of_math():
    # the compiled kernels rely on it for bit-for-bit stages (numba calls libm, as math does)
    from nnsmc import kernels

    x = np.random.default_rng(0).uniform(-20, 20, 20000)
    S, C = np.empty_like(x), np.empty_like(x)
    kernels.sincos(x, S, C)
    assert np.array_equal(S, [math.sin(v) for v in x])
    assert np.array_equal(C, [math.cos(v) for v in x])


def test_a_diverging_trial_leaves_the_batch_and_never_changes_the_others():
    spec = load_spec(None, controllers=["iansmc"], n=6, seed=1,
                     sets=["scenario=matched", "duration=2.0", 'randomize.theta0={dist="choice",values=[0.05,1.4]}'])
    trials = [spec.trial(i) for i in range(6)]
    falls = [t.x0[2] == 1.4 for t in trials]
    assert any(falls) and not all(falls)
    mixed = run_trials(spec, "iansmc", trials)
    alone = run_trials(spec, "iansmc", [t for t, f in zip(trials, falls) if not f])
    assert [m for m, f in zip(mixed, falls) if not f] == alone  # bit for bit
    for tr, m, f in zip(trials, mixed, falls):
        if f:
            assert m["diverged"] and m["t_fail"] < 2.0
            _assert_close(m, single_trial(spec, "iansmc", tr).metrics, 1e-12)  # late max of the cut run included


def test_mujoco_batch_without_disturbance_equals_single_runs():
    spec = _random_spec("mujoco", "none", 2.0, ("smc-sat", "iansmc", "nnsmc"), n=3)
    trials = [spec.trial(i) for i in range(spec.n)]
    for c in spec.controllers:
        for tr, b in zip(trials, run_trials(spec, c, trials)):
            _assert_close(b, single_trial(spec, c, tr).metrics, 1e-12)


@pytest.mark.parametrize("scenario", ["none", "unmatched"])
def test_mujoco_batch_steps_the_single_run_model_bit_for_bit(scenario):
    # the batch's lean model (no floor texture) and its mj_step calls give MujocoPlant's trajectory exactly,
    # with every disturbance too: the same compiled callback at the same stage times
    from nnsmc.sweep.mujoco_batch import BatchMujocoPlant

    spec = _random_spec("mujoco", scenario, 0.3, ("smc-sat",), n=3)
    trials = [spec.trial(i) for i in range(3)]
    plant = BatchMujocoPlant([t.params for t in trials], [t.scenario for t in trials],
                             np.array([t.x0 for t in trials]), spec.run["dt"])
    rows = _batch_rows(plant, make_batch_controller(spec.configs["smc-sat"], 3), 300, spec.run["dt"])
    for j, tr in enumerate(trials):
        assert np.array_equal(rows[:, j, :], single_trial(spec, "smc-sat", tr).x[:300])


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["matched", "unmatched"])
def test_disturbed_mujoco_sweep_trials_replay_as_single_runs(scenario):
    # issue 12: one disturbance semantics, one law, one set of metric accumulators, so a disturbed trial
    # and its --index replay (nnsmc run's code) give the same metrics, bit for bit (the issue asks <= 1e-9)
    spec = _random_spec("mujoco", scenario, 5.0, ALL, n=3)
    trials = [spec.trial(i) for i in range(spec.n)]
    for c in spec.controllers:
        for tr, b in zip(trials, run_trials(spec, c, trials)):
            single = single_trial(spec, c, tr).metrics
            assert max_relative_difference(b, single) == 0.0, (c, tr.index)
            assert b["diverged"] == single["diverged"] and b["reason"] == single["reason"]


def test_mujoco_trials_split_over_threads_give_the_same_bits():
    # nthread = 2 steps the groups of trials in two Python threads (engine.run_trials)
    spec = _random_spec("mujoco", "unmatched", 1.0, ("iansmc", "nnsmc"), n=5)
    trials = [spec.trial(i) for i in range(spec.n)]
    for c in spec.controllers:
        assert run_trials(spec, c, trials, nthread=2) == run_trials(spec, c, trials, nthread=1)


def _batch_plant(plant: str) -> type:
    if plant == "mujoco":
        from nnsmc.sweep.mujoco_batch import BatchMujocoPlant

        return BatchMujocoPlant
    return BatchAnalyticPlant


def _python_loop_only(monkeypatch, plant: str = "mujoco"):
    """The batched plant without its compiled stretches: every step through the Python loop."""
    monkeypatch.setattr(_batch_plant(plant), "fast_forward", None)


def _record_stretches(monkeypatch, plant: str = "mujoco", empty: bool = False) -> list[tuple[int, int, int]]:
    """``(k, k_next, how)`` of every compiled stretch that took at least one step (``empty``: or none)."""
    import threading

    cls = _batch_plant(plant)
    seen, lock, real = [], threading.Lock(), cls.fast_forward

    def spy(self, k, *args, **kwargs):
        k1, how, pending = real(self, k, *args, **kwargs)
        if k1 > k or (empty and how >= 0):
            with lock:
                seen.append((k, k1, how))
        return k1, how, pending

    monkeypatch.setattr(cls, "fast_forward", spy)
    return seen


# trials that fall (theta limit), are thrown by MuJoCo (tiny cart mass: bad acceleration, reset)
# or survive, with all of the paper's disturbances, over several 256-step warning counts
FAILING = ["scenario=unmatched", "duration=0.8", 'randomize.theta0={dist="choice",values=[0.05,1.4,0.2]}',
           'randomize.M={dist="choice",values=[20.0,1e-7,18.0,1e-12]}',
           'randomize.d2_phase={dist="uniform",low=0.0,high=6.28}']


@pytest.mark.parametrize("controller, period", [(c, None) for c in ALL + ("none", "sine")]
                         + [("iansmc", 0.005), ("nnsmc", 0.003)])
def test_mujoco_compiled_loop_gives_the_python_loop_bits(controller, period, monkeypatch):
    # kernels.run_steps runs whole steps of engine._closed_loop; it must be the same loop,
    # also with the force held over several steps (control_period)
    from nnsmc.kernels import RANGE_DONE, STATE_CHECK, TIME_STUCK

    sets = FAILING + ([f"control_period={period}"] if period else [])
    spec = load_spec(None, controllers=[controller], n=12, seed=3, plant="mujoco", sets=sets)
    assert spec.configs[controller].control_every == (round(period / 0.001) if period else 1)
    trials = [spec.trial(i) for i in range(spec.n)]
    with monkeypatch.context() as mp:
        stretches = _record_stretches(mp)
        fast = run_trials(spec, controller, trials, nthread=2)
    with monkeypatch.context() as mp:
        _python_loop_only(mp)
        slow = run_trials(spec, controller, trials, nthread=1)
    assert fast == slow
    reasons = {(r["reason"] or "").split(" ")[0] for r in fast}
    assert "" in reasons and len(reasons) > 1  # some trials survive, some fail
    hows = {how for _, _, how in stretches}
    assert RANGE_DONE in hows  # the compiled path ran, to a warning count or to the last step
    if controller in ("none", "sine"):  # no theta limit: MuJoCo's own resets end them, found mid-stretch
        assert any("mjWARN_BAD" in (r["reason"] or "") for r in fast)
        assert TIME_STUCK in hows
    else:  # the falls are found mid-stretch
        assert STATE_CHECK in hows


def test_mujoco_compiled_loop_hands_a_non_finite_force_and_a_warning_to_python(monkeypatch):
    # forces that overflow mid-run (the law's state has advanced: the loop must use that force)
    # and a finite but huge force, which MuJoCo zeroes with a warning and no reset (found by
    # the warning count every 256 steps)
    from nnsmc.sweep import engine

    def huge_lqr(cfg, n):
        c = make_batch_controller(cfg, n)
        c.scalar.gain[:] = (0.0, 0.0, 1e308, 1e308)  # the law's gain: the batch shares the scalar's array
        return c

    from nnsmc.kernels import BAD_FORCE

    monkeypatch.setattr(engine, "make_batch_controller", huge_lqr)
    spec = load_spec(None, controllers=["lqr"], n=6, seed=3, plant="mujoco",
                     sets=["scenario=unmatched", "duration=1.0",
                           'randomize.theta0={dist="choice",values=[0.05,1.4,0.2]}'])
    trials = [spec.trial(i) for i in range(spec.n)]
    with monkeypatch.context() as mp:
        stretches = _record_stretches(mp)
        fast = run_trials(spec, "lqr", trials, nthread=2)
    assert BAD_FORCE in {how for _, _, how in stretches}  # the overflow was met inside a stretch
    with monkeypatch.context() as mp:
        _python_loop_only(mp)
        assert run_trials(spec, "lqr", trials, nthread=1) == fast
    reasons = [r["reason"] for r in fast]
    assert any(r.startswith("controller returned a non-finite force") for r in reasons)
    assert any("mjWARN_BADCTRL" in r for r in reasons)
    t_fail = [r["t_fail"] for r in fast]
    assert all(0.0 < t < 1.0 for t in t_fail)


@pytest.mark.parametrize("controller, period", [(c, None) for c in ALL + ("none", "sine")]
                         + [("iansmc", 0.005), ("nnsmc", 0.003)])
def test_analytic_compiled_loop_gives_the_python_loop_bits(controller, period, monkeypatch):
    # kernels.run_batch runs whole steps of engine._closed_loop for the analytic plant: the same loop,
    # with trials that fall or blow up mid-stretch, with the force held (control_period), and with
    # stretches cut anywhere by the progress reports (a report at every step, or none)
    from nnsmc.kernels import RANGE_DONE, STATE_CHECK
    from nnsmc.sweep import engine

    sets = ["scenario=unmatched", "duration=0.8", 'randomize.theta0={dist="choice",values=[0.05,1.4,0.2]}',
            'randomize.M={dist="choice",values=[20.0,1e-9,18.0]}',
            'randomize.d2_phase={dist="uniform",low=0.0,high=6.28}'] + ([f"control_period={period}"] if period else [])
    spec = load_spec(None, controllers=[controller], n=9, seed=3, sets=sets)
    trials = [spec.trial(i) for i in range(spec.n)]
    with monkeypatch.context() as mp:
        stretches = _record_stretches(mp, "analytic")
        fast = run_trials(spec, controller, trials)
    with monkeypatch.context() as mp:
        mp.setattr(engine, "REPORT_EVERY_S", 0.0)
        every_step = run_trials(spec, controller, trials, report=lambda done: None)
    with monkeypatch.context() as mp:
        _python_loop_only(mp, "analytic")
        slow = run_trials(spec, controller, trials)
    assert fast == slow == every_step
    hows = {how for _, _, how in stretches}
    assert RANGE_DONE in hows and max(k1 - k for k, k1, _ in stretches) > 100  # the compiled path ran
    if controller not in ("none", "sine"):  # the falls are found mid-stretch
        assert STATE_CHECK in hows
        reasons = {(r["reason"] or "").split(" ")[0] for r in fast}
        assert "" in reasons and len(reasons) > 1  # some trials survive, some fail


def test_analytic_compiled_loop_hands_a_non_finite_force_to_python(monkeypatch):
    # nnsmc's weights overflow at their first update (step 1, inside a stretch) while the state is
    # still finite: the law's state has advanced, so the loop must use that force, not call the law again
    from nnsmc.kernels import BAD_FORCE

    spec = load_spec(None, controllers=["nnsmc"], n=4, seed=3,
                     sets=["scenario=unmatched", "duration=0.5", "nnsmc.gamma=1e308",
                           'randomize.theta0={dist="choice",values=[0.05,0.2]}'])
    trials = [spec.trial(i) for i in range(spec.n)]
    with monkeypatch.context() as mp:
        stretches = _record_stretches(mp, "analytic", empty=True)
        fast = run_trials(spec, "nnsmc", trials)
    with monkeypatch.context() as mp:
        _python_loop_only(mp, "analytic")
        assert run_trials(spec, "nnsmc", trials) == fast
    reasons = [r["reason"] or "" for r in fast]
    assert any(r.startswith("controller returned a non-finite force") for r in reasons), reasons
    assert (1, 1, BAD_FORCE) in stretches, stretches  # met by the compiled loop at its first step


def test_raw_mujoco_data_counts_warnings_as_the_bindings_do():
    # the plant's mjData have no Python wrapper: their warning counts are read at the offset the
    # bindings' own MjData.warning view has; a huge force warns (BADCTRL) in both the same way
    import mujoco

    from nnsmc.plants.mujoco_plant import model_path
    from nnsmc.kernels import step_all
    from nnsmc.plants.mujoco_native import mujoco_functions, mujoco_library, warning_counts

    m = mujoco.MjModel.from_xml_path(str(model_path()))
    lib, fns = mujoco_library(), mujoco_functions()
    raw = lib.mj_makeData(m._address)
    try:
        d = mujoco.MjData(m)
        n_warning = int(mujoco.mjtWarning.mjNWARNING)
        assert warning_counts(raw, n_warning).tolist() == d.warning.number.tolist() == [0] * n_warning
        st, cq = np.zeros((1, 5)), np.full((1, 1), 1e12)
        for _ in range(3):
            d.ctrl[0] = 1e12
            mujoco.mj_step(m, d)
            step_all(fns, np.array([m._address]), np.array([raw]), np.zeros(1, dtype=np.int64), True, 1, cq, st,
                     int(mujoco.mjtState.mjSTATE_CTRL), int(mujoco.mjtState.mjSTATE_FULLPHYSICS))
        counts = warning_counts(raw, n_warning)
        assert counts.tolist() == d.warning.number.tolist()
        assert counts[int(mujoco.mjtWarning.mjWARN_BADCTRL)] > 0
        assert np.array_equal(st[0], np.concatenate([[d.time], d.qpos, d.qvel]))
    finally:
        lib.mj_deleteData(raw)


def test_mujoco_groups_give_the_same_bits_whatever_their_size(monkeypatch):
    from nnsmc.sweep import engine

    spec = _random_spec("mujoco", "unmatched", 0.6, ("iansmc",), n=7)
    trials = [spec.trial(i) for i in range(spec.n)]
    want = run_trials(spec, "iansmc", trials, nthread=1)
    for size in (1, 3, 64):
        monkeypatch.setattr(engine, "GROUP_SIZE", size)
        assert run_trials(spec, "iansmc", trials, nthread=2) == want


def test_threaded_driver_returns_each_loop_and_stops_at_the_first_error():
    from nnsmc.sweep.engine import _drive_threads

    def loop(i, steps, fail_at=None):
        for k in range(steps):
            if k == fail_at:
                raise RuntimeError(f"loop {i} failed")
            yield
        return i * 10

    assert _drive_threads([loop(i, 5 + i) for i in range(5)], 2) == [0, 10, 20, 30, 40]
    later = loop(1, 10_000_000)
    with pytest.raises(RuntimeError, match="loop 0 failed"):
        _drive_threads([loop(0, 100, fail_at=3), later], 2)
    assert later.gi_frame is not None  # stopped long before its end


def test_the_lean_model_is_complete_when_threads_ask_for_it_at_once(monkeypatch):
    # the groups of a MuJoCo chunk build their models in threads at the same moment
    from concurrent.futures import ThreadPoolExecutor

    import mujoco

    from nnsmc.sweep import mujoco_batch

    for _ in range(5):
        monkeypatch.setattr(mujoco_batch, "_LEAN", {})
        with ThreadPoolExecutor(4) as pool:
            paths = list(pool.map(lambda _: mujoco_batch.lean_model_path(), range(4)))
            sizes = list(pool.map(lambda p: p.stat().st_size, paths))
        assert len(set(paths)) == 1 and min(sizes) > 0
        assert mujoco.MjModel.from_xml_path(str(paths[0])).ntex == 0


def test_kernels_keep_numpy_semantics_for_bad_values():
    # a zero determinant or g_S gives inf/NaN (numba's default would raise ZeroDivisionError),
    # and NaN passes the sign and the clips, so the engine sees a non-finite value and stops the trial
    from nnsmc import kernels

    P = np.ones((2, kernels.N_PLANT_COLS))  # ml = inertia = (M+m) inertia = 1: det = 1 - cos^2 = 0 at theta = 0
    X = np.zeros((4, 2))
    kernels.rk4_step(P, X, np.zeros(2), 0.0, 1e-3, True, True, True, True, True, np.zeros(2), np.ones(2))
    assert not np.isfinite(X).any()
    assert math.isnan(kernels.sign(math.nan)) and kernels.sign(-0.0) == 0.0 and kernels.sign(-2.0) == -1.0
    assert math.isnan(kernels.clip(math.nan, -1.0, 1.0)) and kernels.clip(3.0, -1.0, 1.0) == 1.0
    assert math.isnan(kernels.maximum(math.nan, 1.0)) and math.isnan(kernels.maximum(1.0, math.nan))
    spec = _random_spec("analytic", "none", 0.1, ("smc-sat",), n=2)
    ctrl = make_batch_controller(spec.configs["smc-sat"], 2)
    u = ctrl(0.0, np.array([0.0, math.nan]), np.zeros(2), np.zeros(2), np.zeros(2))
    assert math.isfinite(u[0]) and math.isnan(u[1])


def test_every_built_in_controller_has_a_compiled_batched_law():
    for name in ALL + ("none", "sine"):
        assert compiled_law_of(name), name
        assert make_batch_controller(resolve(controller=name), 2).fast() is not None or name == "nnsmc"


# --- the command line: sweep, replay, report ------------------------------------------
def test_sweep_replay_and_report(run_cli, tmp_path):
    out = tmp_path / "sw"
    status, o, e = run_cli("sweep", "--spec", spec_file(tmp_path), "--workers", "1", "--out", out)
    assert status == 0, e
    assert "trial/s" in e  # the progress bar shows the rate and an ETA
    import pandas as pd

    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 24 and list(df.controller.unique()) == ["smc-sat", "nnsmc"]
    assert df.groupby("controller")["index"].apply(list).to_dict() == {c: list(range(12)) for c in ("smc-sat", "nnsmc")}
    assert {"M", "theta0", "d2_phase", *METRIC_KEYS, "reason", "success", "failure", "seed"} <= set(df.columns)
    assert sorted(p.name for p in (out / "parts").iterdir())[:2] == ["nnsmc.000000.parquet", "nnsmc.000001.parquet"]
    # 1 s runs do not reach the target: every run fails with its reason
    assert not df.success.any() and df.failure.str.contains("y_err_late_max").all()
    # replay one run alone: the batched metrics are the table's row, bit for bit
    row = df[(df.controller == "nnsmc") & (df["index"] == 5)].iloc[0]
    status, o, e = run_cli("sweep", "--spec", out / "spec.toml", "--controller", "nnsmc", "--index", "5",
                           "--out", tmp_path / "replay")
    assert status == 0, e
    import json

    batch = json.loads((tmp_path / "replay" / "batch_metrics.json").read_text())
    for k in METRIC_KEYS:
        assert batch[k] == (None if row[k] is None or (isinstance(row[k], float) and math.isnan(row[k])) else row[k]), k
    assert (tmp_path / "replay" / "trajectory.csv").is_file()
    # report
    status, o, e = run_cli("sweep-report", out)
    assert status == 0, e
    text = (out / "REPORT.md").read_text()
    assert "Wilson 95 %" in text and "--index" in text and "replay" in text
    for name in ("success_rate", "metrics", "param_M", "param_theta0", "param_d2_phase"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 5000


def test_wilson_interval():
    lo, hi = wilson(8, 10)
    assert (lo, hi) == pytest.approx((0.4901625, 0.9433178), abs=1e-6)  # textbook values
    assert wilson(0, 20)[0] == 0.0 and wilson(20, 20)[1] == 1.0


@pytest.mark.slow
def test_robustness_section(tmp_path):
    from nnsmc.sweep.robustness import robustness_section, spec_path

    assert spec_path().is_file()
    md, figs = robustness_section(tmp_path, n=4, workers=2)
    for c in ALL:
        assert f"| {c} |" in md
    assert all(Path(f).is_file() for f in figs) and "figures/robustness_success.png" in md
    md2, _ = robustness_section(tmp_path, n=4, workers=2)  # resumes: nothing to run again
    assert "(0 now, 24 reused)" in md2


# --- determinism across executors and interruptions ------------------------------------
@pytest.mark.slow
def test_same_table_with_1_worker_2_workers_and_a_dask_cluster(run_cli, tmp_path):
    spec = spec_file(tmp_path)
    args = ["sweep", "--spec", spec, "--no-progress", "--set", "duration=0.5"]
    assert run_cli(*args, "--workers", "1", "--out", tmp_path / "w1")[0] == 0
    assert run_cli(*args, "--workers", "2", "--out", tmp_path / "w2")[0] == 0
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        status, o, e = run_cli(*args, "--scheduler", cluster.scheduler_address, "--out", tmp_path / "dask")
        assert status == 0, e
    ref = table(tmp_path / "w1")
    assert ref.num_rows == 24
    assert table(tmp_path / "w2").equals(ref)
    assert table(tmp_path / "dask").equals(ref)


@pytest.mark.slow
def test_a_killed_sweep_restarts_and_ends_with_the_uninterrupted_table(run_cli, tmp_path):
    spec = spec_file(tmp_path, SPEC_TOML.replace("n = 12", "n = 48").replace('["smc-sat", "nnsmc"]', '["iansmc"]')
                     .replace("duration = 1.0", "duration = 2.0"))
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "nnsmc", "sweep", "--spec", str(spec), "--workers", "2", "--no-progress", "--out", str(out)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    proc = subprocess.Popen(cmd, start_new_session=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "parts").glob("*.parquet"))) < 3:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    parts = len(list((out / "parts").glob("*.parquet")))
    assert 3 <= parts < 12, parts
    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{parts * 4} found finished" in rerun.stdout
    assert run_cli("sweep", "--spec", spec, "--workers", "1", "--no-progress", "--out", tmp_path / "whole")[0] == 0
    assert table(out).equals(table(tmp_path / "whole"))


def test_input_error_class():
    with pytest.raises(InputError):
        load_spec(None, controllers=["smc-sat"], randomize=["M=uniform"])


# --- a store that verifies what it resumes (issue 16) ------------------------------------
def _finished_sweep(run_cli, tmp_path, name, text=SPEC_TOML):
    (tmp_path / f"{name}-spec").mkdir()
    out = tmp_path / name
    spec = spec_file(tmp_path / f"{name}-spec", text)
    args = ("sweep", "--spec", spec, "--workers", "1", "--no-progress", "--set", "duration=0.2", "--out", out)
    status, _, err = run_cli(*args)
    assert status == 0, err
    return out, args


def _tamper_cases(out, other):
    """(what was done, the expected reason) for each way a part can be wrong."""
    import pyarrow.parquet as pq

    parts = out / "parts"
    yield "foreign seed", lambda: (other / "parts" / "smc-sat.000000.parquet").replace(parts / "smc-sat.000000.parquet"), "seed"
    yield "other controller", lambda: (parts / "nnsmc.000001.parquet").replace(parts / "smc-sat.000001.parquet"), "controller"
    yield "truncated", lambda: (parts / "smc-sat.000002.parquet").write_bytes(
        (parts / "smc-sat.000002.parquet").read_bytes()[:300]), "unreadable"

    def edit_value():
        path = parts / "nnsmc.000000.parquet"
        t = pq.read_table(path)
        col = t.column_names.index("y_err_final")
        t = t.set_column(col, "y_err_final", [[v + 1.0 for v in t.column("y_err_final").to_pylist()]])
        pq.write_table(t, path)  # the claim kept, the contents changed
    yield "edited", edit_value, "checksum"


def test_resume_drops_every_part_that_is_not_what_it_claims(run_cli, tmp_path):
    out, args = _finished_sweep(run_cli, tmp_path, "a")
    other, _ = _finished_sweep(run_cli, tmp_path, "b", SPEC_TOML.replace("seed = 7", "seed = 8"))
    ref = table(out)
    reasons = []
    for _, tamper, reason in _tamper_cases(out, other):
        tamper()
        reasons.append(reason)
    (out / "parts" / ".smc-sat.000003.parquet.abcd.part").write_bytes(b"half a file")  # a killed write's temporary
    (out / "results.parquet").unlink()
    status, o, err = run_cli(*args)
    assert status == 0, err
    dropped = [line for line in err.splitlines() if line.startswith("sweep: dropped")]
    assert len(dropped) == 4, err
    for name, reason in zip(("smc-sat.000000", "smc-sat.000001", "smc-sat.000002", "nnsmc.000000"), reasons):
        assert any(name in line and reason in line for line in dropped), (name, reason, dropped)
    assert "4 found finished" in o  # of 6 parts (4 runs each) 4 dropped and 1 moved away: only nnsmc.000002 stands
    assert not list((out / "parts").glob(".*"))
    assert table(out).equals(ref)


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie (an orphan that exited but was not reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
def test_killed_three_times_with_a_foreign_and_a_corrupt_part_resumes_to_the_whole_table(run_cli, tmp_path):
    # 24 chunks of 4 trials, each long enough (~0.1 s of compiled stepping) that three kills leave the sweep unfinished
    text = SPEC_TOML.replace("n = 12", "n = 96").replace('["smc-sat", "nnsmc"]', '["iansmc"]') \
        .replace("duration = 1.0", "duration = 60.0")
    spec = spec_file(tmp_path, text)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "nnsmc", "sweep", "--spec", str(spec), "--workers", "2", "--no-progress",
           "--out", str(out)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    rng = np.random.default_rng(16)
    children: list[str] = []
    for _ in range(3):  # kill -9 of the main process only, at a random moment after some parts
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        have = len(list((out / "parts").glob("*.parquet"))) if (out / "parts").is_dir() else 0
        deadline = time.monotonic() + 120
        while (len(list((out / "parts").glob("*.parquet"))) if (out / "parts").is_dir() else 0) < have + 1:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
        time.sleep(float(rng.uniform(0.0, 0.2)))
        # this sweep's own workers and resource tracker (not other processes' on the machine)
        children += subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL and children
    time.sleep(1.5)  # the orphaned workers notice their parent is gone (every 0.5 s) and exit
    assert not [p for p in children if _alive(int(p))], "the killed sweep's workers live on"
    other_out = tmp_path / "other"
    (tmp_path / "o").mkdir()
    other = spec_file(tmp_path / "o", text.replace("seed = 7", "seed = 9"))
    assert run_cli("sweep", "--spec", other, "--workers", "1", "--no-progress", "--out", other_out)[0] == 0
    parts = sorted((out / "parts").glob("*.parquet"))
    assert 3 <= len(parts) < 24, len(parts)
    (other_out / "parts" / parts[0].name).replace(parts[0])  # a foreign part under a finished name
    parts[1].write_bytes(parts[1].read_bytes()[: len(parts[1].read_bytes()) // 2])  # a corrupt one
    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    dropped = [line for line in rerun.stderr.splitlines() if line.startswith("sweep: dropped")]
    assert any(parts[0].name in line and "seed" in line for line in dropped), rerun.stderr
    assert any(parts[1].name in line and "unreadable" in line for line in dropped), rerun.stderr
    assert run_cli("sweep", "--spec", spec, "--workers", "1", "--no-progress", "--out", tmp_path / "whole")[0] == 0
    assert table(out).equals(table(tmp_path / "whole"))


def test_a_compiled_stretch_refuses_arrays_out_of_step_with_its_trials():
    # the compiled loops read the per-trial arrays without bounds checks: a force array of the
    # wrong length is refused in Python (plants.analytic.stretch_law, used by both batched plants)
    from nnsmc.metrics import Accumulators
    from nnsmc.sweep.engine import make_batch_plant

    spec = load_spec(None, controllers=["smc-sat"], n=3, seed=3, sets=["duration=0.1"])
    trials = [spec.trial(i) for i in range(3)]
    plant = make_batch_plant(spec, trials)
    ctrl = make_batch_controller(spec.configs["smc-sat"], 3)
    acc = Accumulators(np.full(3, 50), 0.0)
    y, v, th, w = plant.state()
    u = ctrl(0.0, y, v, th, w)
    assert plant.fast_forward(1, 5, ctrl, acc, u, th_lim=1.0, rail=10.0, control_every=1)[0] == 5
    with pytest.raises(RuntimeError, match="out of step with its 3 trials"):
        plant.fast_forward(5, 9, ctrl, acc, u[:2], th_lim=1.0, rail=10.0, control_every=1)
