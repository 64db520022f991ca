"""Users' controllers (issue 12): plugins by file, module, NNSMC_PLUGINS; compiled laws; every command.

A plain :class:`Controller` subclass in a file is used by ``run``, ``crosscheck
--controller``, ``render`` and ``sweep`` (its slow path, per trial), from the
command line; a :func:`nnsmc.laws.compiled_law` runs batched in a sweep and
equals its single runs; ``nnsmc controllers --json`` lists a plugin's parameters.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from nnsmc import plugins
from nnsmc.controllers import controller_class, register
from nnsmc.controllers.base import Controller
from nnsmc.errors import InputError
from nnsmc.sweep.engine import run_trials, single_trial
from nnsmc.sweep.spec import load_spec

PD_PLUGIN = '''
"""A plain Python PD controller: a user's plugin."""
from nnsmc.controllers import Controller, register
from nnsmc.params import Param


@register
class PluginPD(Controller):
    name = "plugin-pd"
    summary = "PD on y and theta with a clipped position error (a plugin)"
    signal_names = ("e",)
    PARAMS = {"kp": Param(855.0, "chosen", "position gain [N/m]"),
              "kd": Param(503.0, "chosen", "velocity gain [N s/m]"),
              "kth": Param(1656.0, "chosen", "angle gain [N/rad]"),
              "kw": Param(286.0, "chosen", "angular rate gain [N s/rad]")}

    def __call__(self, t, x):
        e = min(max(x[0] - self.yd, -0.2), 0.2)
        self.signals = (e,)
        p = self.p
        return p["kp"] * e + p["kd"] * x[1] + p["kth"] * x[2] + p["kw"] * x[3]
'''

LAW_PLUGIN = '''
"""The same PD as a compiled law, with an integral state."""
import math

from nnsmc.laws import compiled_law
from nnsmc.params import Param


@compiled_law("plugin-law", params={"kp": Param(855.0, "chosen", "position gain [N/m]"),
                                    "kd": Param(503.0, "chosen", "velocity gain [N s/m]"),
                                    "kth": Param(1656.0, "chosen", "angle gain [N/rad]"),
                                    "kw": Param(286.0, "chosen", "angular rate gain [N s/rad]"),
                                    "e_max": Param(0.2, "chosen", "position error clip [m]", check="positive")},
              state={"integral": 0.0, "calls": 0.0})
def plugin_law(t, x, p, s):
    e = min(max(x[0] - p.yd, -p.e_max), p.e_max)
    s.integral = s.integral + e * p.dt
    s.calls = s.calls + 1.0
    return p.kp * e + p.kd * x[1] + p.kth * x[2] + p.kw * x[3] + 0.0 * math.sin(t)
'''


@pytest.fixture(scope="module")
def plugin_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("plugins")
    (d / "pd_plugin.py").write_text(PD_PLUGIN)
    (d / "law_plugin.py").write_text(LAW_PLUGIN)
    (d / "broken_plugin.py").write_text("import math\nraise RuntimeError('this plugin is broken')\n")
    return d


@pytest.fixture(autouse=True)
def _keep_env(monkeypatch):
    # --plugin adds to NNSMC_PLUGINS of the process; keep every test's environment its own
    monkeypatch.setenv(plugins.ENV, os.environ.get(plugins.ENV, ""))


def nnsmc_cli(cwd: Path, *args: object, env: dict | None = None, timeout: float = 300.0):
    e = dict(os.environ)
    e.pop(plugins.ENV, None)
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "nnsmc", *map(str, args)], cwd=cwd, env=e, capture_output=True,
                          text=True, timeout=timeout)


# --- loading ------------------------------------------------------------------------
def test_a_plugin_file_loads_once_and_registers(plugin_dir):
    m1 = plugins.load(str(plugin_dir / "pd_plugin.py"))
    m2 = plugins.load(str((plugin_dir / "pd_plugin.py").resolve()))
    assert m1 is m2
    cls = controller_class("plugin-pd")
    assert issubclass(cls, Controller) and cls.__module__ == m1.__name__


@pytest.mark.parametrize("spec, message", [
    ("no_such_dir/x.py", "not found"),
    ("no_such_module_xyz", "not found"),
])
def test_a_missing_plugin_is_one_clear_error(spec, message):
    with pytest.raises(InputError, match=message):
        plugins.load(spec)


def test_a_broken_plugin_names_itself_and_its_error(plugin_dir):
    with pytest.raises(InputError, match=r"broken_plugin\.py' failed to import: RuntimeError: this plugin is broken"):
        plugins.load(str(plugin_dir / "broken_plugin.py"))


def test_a_plugin_cannot_take_a_built_in_name():
    class Impostor(Controller):
        name = "smc"

    with pytest.raises(InputError, match="built-in"):
        register(Impostor)
    assert controller_class("smc") is not Impostor


def test_NNSMC_PLUGINS_is_loaded_on_an_unknown_name(plugin_dir, monkeypatch):
    # a fresh process: the environment variable alone makes the name known
    r = subprocess.run([sys.executable, "-c", "from nnsmc.controllers import controller_class as c; "
                        "print(c('plugin-pd').__name__)"], capture_output=True, text=True,
                       env={**os.environ, plugins.ENV: str(plugin_dir / "pd_plugin.py")}, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "PluginPD"


def test_entry_points_are_loaded(plugin_dir, monkeypatch):
    class EP:
        name, value, group = "pd", "pd_plugin_by_ep", plugins.ENTRY_POINT_GROUP

        def load(self):
            return plugins.load(str(plugin_dir / "pd_plugin.py"))

    monkeypatch.setattr(plugins, "_entry_points", lambda: [EP()])
    assert any("pd_plugin_by_ep" in n for n in plugins.load_configured())


# --- a plain Python controller through every command ---------------------------------------
def test_plain_plugin_runs_in_run_crosscheck_render_and_sweep(plugin_dir, tmp_path):
    plug = plugin_dir / "pd_plugin.py"
    r = nnsmc_cli(tmp_path, "run", "--plugin", plug, "--controller", "plugin-pd", "--plant", "mujoco",
                  "--duration", "3", "--out", "run")
    assert r.returncode == 0, r.stderr
    header = (tmp_path / "run" / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t,y,y_dot,theta,theta_dot,u,e"
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["controller"] == "plugin-pd"

    r = nnsmc_cli(tmp_path, "crosscheck", "--plugin", plug, "--controller", "plugin-pd", "--duration", "2",
                  "--out", "cc")
    assert r.returncode == 0, r.stderr
    report = json.loads((tmp_path / "cc" / "crosscheck.json").read_text())
    closed = [t for t in report["trajectories"] if t["controller"] == "plugin-pd"]
    assert len(closed) == 1 and report["closed_loop"] == [closed[0]["case"]]
    assert closed[0]["max_abs_dtheta"] < 1e-6  # a smooth law: the plants agree in closed loop too

    r = nnsmc_cli(tmp_path, "sweep", "--plugin", plug, "--controller", "plugin-pd", "--n", "4", "--seed", "3",
                  "--set", "duration=1", "--randomize", "M=uniform:16,24", "--workers", "2", "--no-progress",
                  "--out", "sw")
    assert r.returncode == 0, r.stderr
    slow = [ln for ln in r.stderr.splitlines() if "slow path" in ln]
    assert len(slow) == 1 and "plugin-pd" in slow[0]
    import pandas as pd

    df = pd.read_parquet(tmp_path / "sw" / "results.parquet")
    assert len(df) == 4 and set(df.controller) == {"plugin-pd"} and not df.diverged.any()

    # the slow path is nnsmc run's loop: a row is what the single run gives
    spec = load_spec(tmp_path / "sw" / "spec.toml")
    plugins.load(str(plug))
    tr = spec.trial(2)
    row = df[df["index"] == 2].iloc[0]
    single = single_trial(spec, "plugin-pd", tr).metrics
    for k in ("y_err_final", "iae_y", "theta_max", "chattering"):
        assert row[k] == single[k], k


def test_render_draws_a_plugin_run(plugin_dir, tmp_path):
    from nnsmc.report.gl import available_backends

    if not available_backends():
        pytest.skip("no OpenGL backend (libOSMesa or EGL) on this machine")
    plug = plugin_dir / "pd_plugin.py"
    r = nnsmc_cli(tmp_path, "run", "--plugin", plug, "--controller", "plugin-pd", "--duration", "0.5",
                  "--out", "run")
    assert r.returncode == 0, r.stderr
    r = nnsmc_cli(tmp_path, "render", "run", "--plugin", plug, "--out", "v.mp4", "--width", "160", "--height",
                  "120", "--fps", "10", "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "v.mp4").stat().st_size > 1000


def test_controllers_json_lists_the_plugins_parameters(plugin_dir, tmp_path):
    r = nnsmc_cli(tmp_path, "controllers", "--json", "--plugin", plugin_dir / "pd_plugin.py",
                  env={plugins.ENV: str(plugin_dir / "law_plugin.py")})
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    pd_, law = info["plugin-pd"], info["plugin-law"]
    assert pd_["origin"].startswith("plugin") and not pd_["compiled_law"]
    assert law["compiled_law"] and info["iansmc"]["compiled_law"] and info["iansmc"]["origin"] == "built-in"
    assert pd_["parameters"]["kp"] == {"default": 855.0, "source": "chosen", "kind": "float", "check": "finite",
                                       "optional": False, "doc": "position gain [N/m]"}
    assert set(law["parameters"]) == {"kp", "kd", "kth", "kw", "e_max"}
    # the built-in table is complete: every parameter of every built-in controller, with its source
    for name in ("smc", "smc-sat", "iansmc", "nnsmc", "lqr", "stsmc", "swingup", "none", "sine"):
        assert set(info[name]["parameters"]) == set(controller_class(name).PARAMS)
        assert all(p["source"] in ("paper", "chosen") for p in info[name]["parameters"].values())


def test_unknown_controller_and_broken_plugin_on_the_command_line(plugin_dir, tmp_path):
    r = nnsmc_cli(tmp_path, "run", "--controller", "plugin-pd", "--out", "x")
    assert r.returncode == 2 and r.stderr.startswith("nnsmc: error: unknown controller 'plugin-pd'")
    r = nnsmc_cli(tmp_path, "run", "--plugin", plugin_dir / "broken_plugin.py", "--controller", "smc", "--out", "x")
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "this plugin is broken" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "x").exists()


# --- a compiled law ------------------------------------------------------------------------
def _law_spec(plant: str, scenario: str = "matched"):
    return load_spec(None, controllers=["plugin-law"], plant=plant, n="5", seed="11",
                     sets=[f"scenario={scenario}", "duration=2.0"],
                     randomize=["M=uniform:16,24", "theta0=uniform:-0.2,0.2", "L=uniform:0.27,0.33"])


def test_compiled_law_in_a_batched_sweep_equals_its_single_runs(plugin_dir):
    plugins.load(str(plugin_dir / "law_plugin.py"))
    from nnsmc.sweep.batch_controllers import BatchCompiledLaw, make_batch_controller
    from nnsmc.plants.analytic import BatchAnalyticPlant

    spec = _law_spec("analytic")
    trials = [spec.trial(i) for i in range(spec.n)]
    assert isinstance(make_batch_controller(spec.configs["plugin-law"], 2), BatchCompiledLaw)
    for tr, b in zip(trials, run_trials(spec, "plugin-law", trials)):
        s = single_trial(spec, "plugin-law", tr).metrics
        for k in ("y_err_final", "theta_max", "u_max", "diverged", "iae_y", "ise_theta", "effort", "chattering"):
            assert b[k] == s[k], k  # the same kernels and the same metric accumulators: the very same bits

    # the trajectory itself, bit for bit: the batch of 5 and the single runs of the same kernel
    plant = BatchAnalyticPlant([t.params for t in trials], [t.scenario for t in trials],
                               np.array([t.x0 for t in trials]), spec.run["dt"])
    ctrl = make_batch_controller(spec.configs["plugin-law"], len(trials))
    dt = spec.run["dt"]
    rows = []
    for k in range(600):
        x = plant.state()
        rows.append(np.stack(x, axis=1))
        plant.step(ctrl(k * dt, *x), k)
    rows = np.array(rows)
    for j, tr in enumerate(trials):
        single = single_trial(spec, "plugin-law", tr)
        assert np.array_equal(rows[:, j, :], single.x[:600])
        # the per-trial state is the single run's signal column, after the same number of calls
        assert ctrl.S["calls"][j] == 600.0 and single.column("calls")[599] == 600.0
        assert ctrl.S["integral"][j] == single.column("integral")[599]


def test_compiled_law_rules_are_checked():
    from nnsmc.laws import compiled_law
    from nnsmc.params import Param

    with pytest.raises(InputError, match="reserved"):
        compiled_law("bad-law-1", params={"yd": Param(1.0, "chosen", "x")})
    with pytest.raises(InputError, match="numbers only"):
        compiled_law("bad-law-2", params={"mode": Param("a", "chosen", "x", kind="str")})


def test_a_law_numba_cannot_compile_is_one_line_of_bad_input(tmp_path):
    (tmp_path / "bad_law.py").write_text(textwrap.dedent('''
        from nnsmc.laws import compiled_law

        @compiled_law("plugin-bad-law", params={})
        def bad(t, x, p, s):
            return {"not": "a number"}[0]
    '''))
    r = nnsmc_cli(tmp_path, "run", "--plugin", "bad_law.py", "--controller", "plugin-bad-law", "--duration", "0.1",
                  "--out", "run")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and "does not compile in numba's nopython mode" in lines[0], r.stderr
