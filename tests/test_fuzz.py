"""Random command lines from the documented options and values (issue 16): in range, at the edges,
and just beyond.  Every outcome is exit 0, 1 or 2, never a traceback or an internal error, and an
exit 2 leaves nothing behind.

The CI budget is small (``FUZZ_EXAMPLES``); ``pytest --hypothesis-profile=long tests/test_fuzz.py``
draws thousands.  Durations stay short so that each case is a fraction of a second.
"""

from __future__ import annotations

import itertools

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

# per test: 40 in CI; the "long" profile (tests/conftest.py) raises it (the profile is loaded before this import)
FUZZ_EXAMPLES = settings.get_profile("long").max_examples if settings.get_current_profile_name() == "long" else 40
_counter = itertools.count()

NUMBERS = ["0", "-0", "1", "-1", "0.5", "2", "1e-320", "1e-300", "1e-12", "1e12", "1e300", "1e308", "2e308",
           "nan", "inf", "-inf", "abc", "", "0x10", "1_000"]
CONTROLLERS = ["none", "sine", "smc", "smc-sat", "iansmc", "nnsmc", "lqr", "stsmc", "swingup", "pid"]
SETS = ["M", "m", "L", "g", "J", "l", "d1", "d2_amp", "d2_omega", "fu1_gain", "eta", "phi", "eta1", "K", "gamma",
        "rbf_nodes", "rbf_per_dim", "rbf_width", "sigma_min", "u_max", "amplitude", "omega", "C", "k1",
        "noise_theta", "delay", "force_limit", "push_force", "push_time", "control_period", "theta_limit", "kp",
        "m_p", "L_r", "m2", "l2", "J1"]  # the family's (issue 14)


def _no_partial_files(out):
    """Nothing under ``out``: no file and no directory (an empty directory made before the refusal counts too),
    except a directory the test made itself, which must stay empty."""
    return not out.exists() or (out.name.startswith(("plot", "render")) and not any(out.iterdir()))


def _check(status, err, out):
    assert status in (0, 1, 2), (status, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if status == 2:
        assert _no_partial_files(out), sorted(p.name for p in out.iterdir())
        assert err.strip().count("\n") == 0, err  # one line


def _run_argv(command, out, opts, sets):
    """``command --out OUT`` with the drawn run options (a short default duration) and ``--set`` pairs."""
    argv = [command, "--out", out]
    for k, v in opts.items():
        argv += [k, v]
    if "--duration" not in opts:
        argv += ["--duration", "0.05"]
    for k, v in sets:
        argv += ["--set", f"{k}={v}"]
    return argv


run_args = st.fixed_dictionaries({}, optional={
    "--plant": st.sampled_from(["analytic", "mujoco", "gazebo"]),
    "--controller": st.sampled_from(CONTROLLERS),
    "--scenario": st.sampled_from(["none", "matched", "unmatched", "windy"]),
    "--mass-scale": st.sampled_from(NUMBERS),
    "--duration": st.sampled_from(["0.02", "0.05", "0.001", "0", "-1", "1e-9", "abc", "0.0205"]),
    "--dt": st.sampled_from(["0.001", "0.002", "0.0005", "0", "-0.001", "1e-300", "nan", "2", "abc"]),
    "--x0": st.sampled_from(["0,0,0.1,0", "0,0,3.2,0", "0,0,nan,0", "1e308,0,0,0", "0,0", "0,0,0,0,0",
                             "a,b,c,d", "0,0,1e-320,0"]),
    "--yd": st.sampled_from(NUMBERS),
    "--seed": st.sampled_from(["0", "1", "-1", str(2**64), "x"]),
    "--design": st.sampled_from(["default", "paper", "fancy", "auto"]),
    "--system": st.sampled_from(["cartpole", "crane", "furuta", "pendubot", "acrobot", "tokamak"]),
})
set_args = st.lists(st.tuples(st.sampled_from(SETS), st.sampled_from(NUMBERS)), max_size=3)


@settings(max_examples=FUZZ_EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(opts=run_args, sets=set_args)
def test_fuzz_run(run_cli, tmp_path, opts, sets):
    out = tmp_path / f"out{next(_counter)}"
    status, _, err = run_cli(*_run_argv("run", out, opts, sets))
    _check(status, err, out)


@settings(max_examples=FUZZ_EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(c=st.lists(st.sampled_from(["--c1", "--c2", "--alpha1", "--alpha2"]), max_size=4, unique=True),
       values=st.lists(st.sampled_from(NUMBERS), min_size=4, max_size=4), sets=set_args,
       design=st.sampled_from([None, "default", "paper", "fancy"]), as_json=st.booleans())
def test_fuzz_check_surface(run_cli, tmp_path, c, values, sets, design, as_json):
    argv = ["check-surface"]
    for name, v in zip(c, values):
        argv += [name, v]
    for k, v in sets:
        argv += ["--set", f"{k}={v}"]
    if design:
        argv += ["--design", design]
    if as_json:
        argv.append("--json")
    status, out, err = run_cli(*argv)
    _check(status, err, tmp_path / "nothing")
    if as_json and status in (0, 1):
        import json

        json.loads(out, parse_constant=lambda name: pytest.fail(f"bare {name} in JSON"))


@settings(max_examples=FUZZ_EXAMPLES // 2, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(n=st.sampled_from(["1", "2", "0", "-1", "1e9", "x"]),
       controller=st.sampled_from(["smc-sat", "iansmc", "pid"]),
       randomize=st.lists(st.sampled_from(
           ["M=uniform:16,24", "M=uniform:24,16", "m=uniform:-1,2", "theta0=normal:0,1,9,10",
            "M=loguniform:1e-300,1e300", "L=uniform:1e-320,1e-319", "M=grid:16,20,24", "Q=uniform:0,1",
            "M=cauchy:0,1", "d2_phase=uniform:0,6.283", "M=uniform:1e300,1e308"]), max_size=2),
       sets=st.lists(st.tuples(st.sampled_from(["duration", "dt", "mass_scale", "eta"]),
                               st.sampled_from(["0.02", "0.05", "0", "-1", "nan", "1e-300"])), max_size=2))
def test_fuzz_sweep(run_cli, tmp_path, n, controller, randomize, sets):
    out = tmp_path / f"sw{next(_counter)}"
    argv = ["sweep", "--controller", controller, "--n", n, "--no-progress", "--workers", "1", "--out", out]
    for r in randomize:
        argv += ["--randomize", r]
    if not any(k == "duration" for k, _ in sets):
        argv += ["--set", "duration=0.02"]
    for k, v in sets:
        argv += ["--set", f"{k}={v}"]
    status, _, err = run_cli(*argv)
    _check(status, err, out)


@settings(max_examples=FUZZ_EXAMPLES // 2, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(opts=run_args, sets=set_args)
def test_fuzz_compare(run_cli, tmp_path, opts, sets):
    out = tmp_path / f"cmp{next(_counter)}"
    opts = {k: v for k, v in opts.items() if k != "--plant"}  # compare runs both plants
    status, _, err = run_cli(*_run_argv("compare", out, opts, sets))
    _check(status, err, out)


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    from nnsmc.cli import main

    base = tmp_path_factory.mktemp("fuzzruns")
    for name, ctrl in (("a", "smc-sat"), ("b", "iansmc")):
        assert main(["run", "--controller", ctrl, "--duration", "0.1", "--out", str(base / name)]) == 0
    return base


@settings(max_examples=FUZZ_EXAMPLES // 2, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(dirs=st.lists(st.sampled_from(["a", "b", "missing", "a/trajectory.csv"]), min_size=1, max_size=3),
       columns=st.sampled_from([None, "y,theta,u", "S", "t", "y,,u", "nope", "u_cmd", "y,y"]),
       window=st.sampled_from([None, "0,0.05", "0.05,0", "0,0", "nan,1", "5,6", "a,b", "0", "-1,1e308"]),
       name=st.sampled_from(["p.png", "p.jpg", "sub/p.png", "p"]))
def test_fuzz_plot(run_cli, two_runs, tmp_path, dirs, columns, window, name):
    sub = tmp_path / f"plot{next(_counter)}"
    sub.mkdir()
    argv = ["plot", *[str(two_runs / d) for d in dirs], "--out", sub / name]
    if columns is not None:
        argv += ["--columns", columns]
    if window is not None:
        argv += [f"--window={window}"]
    status, _, err = run_cli(*argv)
    _check(status, err, sub)


@settings(max_examples=FUZZ_EXAMPLES // 2, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(opts=st.fixed_dictionaries({}, optional={
    "--width": st.sampled_from(["64", "16", "0", "-2", "33", "1e9", "abc", "4000"]),
    "--height": st.sampled_from(["48", "16", "0", "31", "nan"]),
    "--fps": st.sampled_from(["5", "1", "0", "-1", "nan", "inf", "1e6", "x"]),
    "--camera": st.sampled_from(["wide", "free", "track", "nope"]),
    "--start": st.sampled_from(["0", "0.05", "-1", "5", "nan"]),
    "--end": st.sampled_from(["0.1", "0", "0.05", "1e308", "x"]),
    "--samples": st.sampled_from(["0", "2", "3", "-1"]),
}), name=st.sampled_from(["v.mp4", "v.webm", "v.gif", "v.avi", "sub/v.mp4", "v"]),
   poster=st.sampled_from([None, "p.png", "p.jpg"]))
def test_fuzz_render(run_cli, two_runs, tmp_path, opts, name, poster):
    sub = tmp_path / f"render{next(_counter)}"
    sub.mkdir()
    argv = ["render", two_runs / "a", "--out", sub / name, "--workers", "1"]
    for k, v in opts.items():
        argv += [f"{k}={v}"]
    if "--width" not in opts:
        argv += ["--width", "64", "--height", "48"]
    if "--fps" not in opts:
        argv += ["--fps", "5"]
    if poster:
        argv += ["--poster", sub / poster]
    status, _, err = run_cli(*argv)
    _check(status, err, sub)


@settings(max_examples=FUZZ_EXAMPLES // 4, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(controller=st.sampled_from(["iansmc", "nnsmc", "iansmc", "smc-sat", "pid", ""]),
       budget=st.sampled_from(["15", "15", "14", "0", "-1", "1e9", "1000001", "15.5", "x"]),
       seed=st.sampled_from(["0", "1", "-1", str(2**64), "x"]),
       existing=st.booleans(), overwrite=st.booleans())
def test_fuzz_tune(run_cli, tmp_path, controller, budget, seed, existing, overwrite):
    # a valid draw costs its budget's runs (15 at the least, about 3 s), so this test draws fewer cases
    out = tmp_path / f"tune{next(_counter)}"
    if existing:
        out.mkdir()
        (out / "tuned.toml").write_text("# the user's\n")
    argv = ["tune", "--controller", controller, "--budget", budget, "--seed", seed, "--out", out, "--no-progress"]
    if overwrite:
        argv.append("--overwrite")
    status, _, err = run_cli(*argv)
    assert status in (0, 1, 2), (status, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if status == 2:
        assert err.strip().count("\n") == 0, err
        # a refusal leaves what was there: nothing, or the user's file untouched
        assert (not out.exists()) if not existing else (out / "tuned.toml").read_text() == "# the user's\n"
    if status == 0:
        assert {"tuned.toml", "tune.json", "tune.png"} <= {p.name for p in out.iterdir()}
