"""The ``nnsmc`` command line: outputs of ``run``, bad input, config files."""

from __future__ import annotations

import json
import mujoco
import numpy as np
import pytest

from nnsmc.metrics import METRIC_KEYS
from nnsmc.outputs import read_trajectory
from nnsmc.params import SOURCES


def load(out, name):
    return json.loads((out / name).read_text())


def valued_groups(cfg: dict) -> dict[str, dict]:
    return {g: cfg[g] for g in ("run", "nominal_plant", "scenario_params", "controller_params")}


def test_run_mujoco_sine_writes_trajectory_metrics_config(run_cli, tmp_path):
    out = tmp_path / "out"
    status, stdout, stderr = run_cli("run", "--plant", "mujoco", "--controller", "sine", "--duration", "1",
                                     "--set", "amplitude=3", "--out", out)
    assert status == 0, stderr
    assert "completed" in stdout and stderr == ""

    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].startswith("t,y,y_dot,theta,theta_dot,u")
    assert len(lines) - 1 == 1001  # t = 0, 1 ms, ..., 1 s
    columns, data = read_trajectory(out / "trajectory.csv")
    assert data[0, 0] == 0.0 and data[-1, 0] == 1.0
    assert data[0, 1:5].tolist() == [0.0, 0.0, 0.1, 0.0]  # the paper's x0
    # The force really is 3 sin(2 t) (CSV floats are written round-trip exact).
    np.testing.assert_allclose(data[:, 5], 3.0 * np.sin(2.0 * data[:, 0]), rtol=0, atol=1e-15)

    m = load(out, "metrics.json")
    assert set(m) == set(METRIC_KEYS) | {"reason"}
    assert m["diverged"] is False and m["reason"] is None
    # The last row's force is never applied; the largest applied one is 3 sin(2 t) near t = pi/4.
    assert m["u_max"] == np.abs(data[:-1, 5]).max() and m["u_max"] == pytest.approx(3.0, abs=1e-5)

    cfg = load(out, "config.json")
    assert cfg["plant"] == "mujoco" and cfg["controller"] == "sine"
    for group, values in valued_groups(cfg).items():
        assert values, group
        for name, entry in values.items():
            assert set(entry) == {"value", "source"}, (group, name, entry)
            assert entry["source"] in SOURCES, (group, name, entry)
    assert cfg["controller_params"]["amplitude"] == {"value": 3.0, "source": "user"}
    assert cfg["controller_params"]["omega"]["source"] == "chosen"
    assert cfg["run"]["duration"] == {"value": 1.0, "source": "user"}
    assert cfg["nominal_plant"]["M"] == {"value": 20.0, "source": "paper"}
    assert cfg["run"]["x0"] == {"value": [0.0, 0.0, 0.1, 0.0], "source": "paper"}
    assert cfg["versions"]["mujoco"] == mujoco.__version__
    assert {"nnsmc", "numpy", "python"} <= set(cfg["versions"])


def test_diverged_run_exits_1_and_still_writes_its_files(run_cli, tmp_path):
    # A stabilising controller held to |theta| <= 0.05 rad fails at once from theta0 = 0.1.
    out = tmp_path / "out"
    status, stdout, stderr = run_cli("run", "--controller", "smc", "--set", "theta_limit=0.05", "--duration", "1",
                                     "--out", out)
    assert status == 1, stderr
    assert "DIVERGED" in stdout
    m = load(out, "metrics.json")
    assert m["diverged"] is True and "theta_limit" in m["reason"] and m["t_fail"] == 0.0
    assert (out / "trajectory.csv").is_file() and (out / "config.json").is_file()


BAD = {
    "unknown controller": ["--controller", "bogus"],
    "unknown --set parameter": ["--set", "bogus=1"],
    "--set M=-1": ["--set", "M=-1"],
    "--set m=0": ["--set", "m=0"],
    "--set L=0": ["--set", "L=0"],
    "--x0 with nan": ["--x0", "0,0,nan,0"],
    "--x0 with 3 numbers": ["--x0", "0,0,0.1"],
    "--dt 0": ["--dt", "0"],
    "--dt -1": ["--dt", "-1"],
    "--config missing.toml": ["--config", "missing.toml"],
    "--config broken.toml": ["--config", "broken.toml"],
    "--set without =": ["--set", "M"],
    "unknown --scenario": ["--scenario", "bogus"],
    "unknown --plant (argparse)": ["--plant", "bogus"],
    "duration not a multiple of dt": ["--duration", "0.0015"],
    "--set amplitude=abc": ["--controller", "sine", "--set", "amplitude=abc"],
}


@pytest.mark.parametrize("args", BAD.values(), ids=BAD.keys())
def test_bad_input_is_one_line_and_status_2(run_cli, one_line_error, tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "broken.toml").write_text('controller = "sine"\n[params\namplitude = 3\n')
    out = tmp_path / "out"
    status, stdout, stderr = run_cli("run", "--out", out, *args)
    line = one_line_error(status, stdout, stderr)
    assert "internal error" not in line
    assert not out.exists(), "bad input must be refused before anything is written"


def test_bad_option_in_a_real_process_has_no_traceback(run_module, tmp_path):
    for args in (["run", "--out", "o", "--set", "M=-1"], ["run", "--out", "o", "--plant", "bogus"],
                 ["run", "--out", "o", "--config", "missing.toml"]):
        proc = run_module(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr
        assert proc.stderr.startswith("nnsmc: error:") and len(proc.stderr.splitlines()) == 1, proc.stderr
    assert not (tmp_path / "o").exists()


def test_existing_non_empty_out_dir_is_refused_without_overwrite(run_cli, one_line_error, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    status, stdout, stderr = run_cli("run", "--duration", "0.01", "--out", out)
    line = one_line_error(status, stdout, stderr)
    assert "--overwrite" in line
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    status, _, stderr = run_cli("run", "--duration", "0.01", "--out", out, "--overwrite")
    assert status == 0, stderr
    assert (out / "trajectory.csv").is_file() and (out / "keep.txt").read_text() == "precious"


def test_empty_existing_out_dir_is_accepted(run_cli, tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    status, _, stderr = run_cli("run", "--duration", "0.01", "--out", out)
    assert status == 0, stderr


CONFIG = """\
controller = "sine"
plant = "mujoco"
duration = 0.5

[params]
amplitude = 3.0
omega = 1.0
M = 25.0
"""


def test_config_file_is_used_and_marked_user(run_cli, tmp_path):
    (tmp_path / "run.toml").write_text(CONFIG)
    out = tmp_path / "out"
    status, _, stderr = run_cli("run", "--config", tmp_path / "run.toml", "--out", out)
    assert status == 0, stderr
    cfg = load(out, "config.json")
    assert cfg["controller"] == "sine" and cfg["plant"] == "mujoco"
    assert cfg["controller_params"]["amplitude"] == {"value": 3.0, "source": "user"}
    assert cfg["controller_params"]["omega"] == {"value": 1.0, "source": "user"}
    assert cfg["nominal_plant"]["M"] == {"value": 25.0, "source": "user"}
    assert cfg["nominal_plant"]["m"]["source"] == "paper"  # untouched values keep their source
    assert cfg["run"]["duration"] == {"value": 0.5, "source": "user"}
    assert cfg["run"]["dt"]["source"] == "chosen"
    _, data = read_trajectory(out / "trajectory.csv")
    assert len(data) == 501
    np.testing.assert_allclose(data[:, 5], 3.0 * np.sin(data[:, 0]), rtol=0, atol=1e-15)


def test_set_and_flags_are_applied_after_config(run_cli, tmp_path):
    (tmp_path / "run.toml").write_text(CONFIG)
    out = tmp_path / "out"
    status, _, stderr = run_cli("run", "--config", tmp_path / "run.toml", "--set", "amplitude=4",
                                "--duration", "0.25", "--plant", "analytic", "--out", out)
    assert status == 0, stderr
    cfg = load(out, "config.json")
    assert cfg["controller_params"]["amplitude"] == {"value": 4.0, "source": "user"}
    assert cfg["controller_params"]["omega"]["value"] == 1.0  # still from the file
    assert cfg["run"]["duration"]["value"] == 0.25 and cfg["plant"] == "analytic"
    _, data = read_trajectory(out / "trajectory.csv")
    assert len(data) == 251
    np.testing.assert_allclose(data[:, 5], 4.0 * np.sin(data[:, 0]), rtol=0, atol=1e-15)


def test_config_with_unknown_key_is_refused(run_cli, one_line_error, tmp_path):
    (tmp_path / "run.toml").write_text('controler = "sine"\n')
    status, stdout, stderr = run_cli("run", "--config", tmp_path / "run.toml", "--out", tmp_path / "out")
    assert "controler" in one_line_error(status, stdout, stderr)


def test_crosscheck_command_passes_and_writes_its_report(run_cli, tmp_path):
    out = tmp_path / "cc"
    status, stdout, stderr = run_cli("crosscheck", "--out", out)
    assert status == 0, stderr
    report = load(out, "crosscheck.json")
    assert report["passed"] is True
    assert all(r["max_abs_dtheta"] <= 1e-6 for r in report["trajectories"])
    assert "Within tolerance" in (out / "crosscheck.md").read_text()
