"""The examples/ folder runs as its README says, and does what it claims.

Each script runs in a subprocess (its own interpreter, as a user runs it) with
a temporary output directory and the temporary directory as working
directory, so nothing is written into the repository; the custom controller's
own tests run through pytest in a subprocess; the notebook runs through
nbclient on the ``python3`` kernel, which must be this interpreter.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
MYPD = EXAMPLES / "custom_controller" / "mypd.py"


def run_python(args: list[object], cwd: Path, timeout: float = 240.0) -> subprocess.CompletedProcess:
    """``python ARGS`` in ``cwd``; no byte-code written (the examples live in the source tree)."""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONWARNINGS", None)
    return subprocess.run([sys.executable, *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def assert_clean(proc: subprocess.CompletedProcess, status: int = 0) -> None:
    assert proc.returncode == status, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr


def test_examples_readme_describes_every_example():
    text = (EXAMPLES / "README.md").read_text(encoding="utf-8")
    files = sorted(p.relative_to(EXAMPLES).as_posix() for p in EXAMPLES.rglob("*")
                   if p.is_file() and p.suffix in (".py", ".ipynb") and "__pycache__" not in p.parts)
    assert files == ["custom_controller/mypd.py", "custom_controller/test_mypd.py", "monte_carlo.py",
                     "render_video.py", "two_plants.ipynb"]
    for name in files:
        assert name in text, f"examples/README.md does not mention {name}"


# --- 1. a custom controller ---------------------------------------------------------
def test_custom_controller_tests_pass(tmp_path):
    """``pytest examples/custom_controller``: every test of the plugin runs and passes."""
    proc = run_python(["-m", "pytest", EXAMPLES / "custom_controller", "-q", "-p", "no:cacheprovider"], tmp_path)
    assert_clean(proc)
    summary = proc.stdout.strip().splitlines()[-1]
    assert re.match(r"^7 passed in ", summary), proc.stdout  # 4 stabilisation, 2 disturbance, 1 agreement


def test_custom_controller_is_a_cli_plugin(run_module, tmp_path, one_line_error):
    """``nnsmc run --plugin examples/custom_controller/mypd.py --controller mypd``, on the MuJoCo twin."""
    out = tmp_path / "pd"
    proc = run_module("run", "--plugin", MYPD, "--controller", "mypd", "--plant", "mujoco", "--scenario", "matched",
                      "--mass-scale", "1.2", "--duration", "3", "--out", out)
    assert_clean(proc)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["diverged"] is False and metrics["theta_max"] < 0.25
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.split(",")[-1] == "S"  # the controller's signal, as declared
    config = json.loads((out / "config.json").read_text())
    assert config["controller"] == "mypd"
    assert config["controller_params"]["lam"] == {"value": 50.0, "source": "chosen"}
    # the plugin declares smc's surface parameters, so nnsmc run checks its surface: the printed design is refused
    bad = run_module("run", "--plugin", MYPD, "--controller", "mypd", "--design", "paper", "--duration", "1",
                     "--out", tmp_path / "paper")
    assert "sliding surface not admissible" in one_line_error(bad.returncode, bad.stdout, bad.stderr)
    assert not (tmp_path / "paper").exists()


# --- 2. a Monte Carlo study ----------------------------------------------------------
def load_script(name: str):
    """An example script as a module (its ``main(argv)`` raises nnsmc's errors instead of printing them)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"example_{Path(name).stem}", EXAMPLES / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow  # ~10 s of CPU, 20-25 s of wall time on the shared test machine
def test_monte_carlo_script(tmp_path):
    import pandas as pd

    from nnsmc.errors import InputError

    out = tmp_path / "mc"
    n = 12  # runs per controller: indices 6, 8 and 11 of seed 0 are plants IANSMC fails on
    proc = run_python([EXAMPLES / "monte_carlo.py", "--n", n, "--out", out], tmp_path)
    assert_clean(proc)
    summary = json.loads((out / "summary.json").read_text())
    df = pd.read_parquet(out / "sweep" / "results.parquet")
    assert summary["runs"] == len(df) == 2 * n
    rows = {r["controller"]: r for r in summary["controllers"]}
    assert list(rows) == ["iansmc", "nnsmc"]
    for name, r in rows.items():
        sub = df[df.controller == name]
        assert r["runs"] == len(sub) == n and r["successes"] == int(sub.success.sum())
        assert r["low"] <= r["rate"] <= r["high"] and 0 < r["high"] - r["low"] < 0.6  # Wilson 95 %
        assert f"{r['successes']:>4}/{n}" in proc.stdout
    # paired: the same index is the same plant for both controllers
    pairs = df.pivot(index="index", columns="controller", values="M")
    assert (pairs.iansmc == pairs.nnsmc).all() and pairs.iansmc.min() >= 5.0 and pairs.iansmc.max() <= 80.0
    assert sum(summary["paired"].values()) == n
    # what the study shows (seed 0): nnsmc succeeds on every plant, iansmc fails on the heaviest carts only
    assert rows["nnsmc"]["successes"] == n
    failed = df[(df.controller == "iansmc") & ~df.success]
    assert len(failed) > 0 and failed.M.min() > 30.0
    for png in ("success_rate.png", "success_vs_M.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (out / png).stat().st_size > 10_000

    # bad input and the --overwrite contract, in this process (the command line's wrapper only prints the error)
    script = load_script("monte_carlo.py")
    with pytest.raises(InputError, match="--overwrite"):
        script.main(["--n", "2", "--out", str(out)])
    with pytest.raises(InputError, match="n = 0"):
        script.main(["--n", "0", "--out", str(tmp_path / "bad")])
    assert not (tmp_path / "bad").exists()
    assert script.main(["--n", "2", "--out", str(out), "--overwrite"]) == 0
    assert len(pd.read_parquet(out / "sweep" / "results.parquet")) == 4  # nothing of the first study survives
    assert json.loads((out / "summary.json").read_text())["runs"] == 4


# --- 3. a video ----------------------------------------------------------------------
def test_video_script(tmp_path):
    import mediapy

    from nnsmc.report.video import find_ffmpeg

    out = tmp_path / "video"
    proc = run_python([EXAMPLES / "render_video.py", "--duration", "1", "--fps", "10", "--out", out], tmp_path)
    assert_clean(proc)
    mediapy.set_ffmpeg(find_ffmpeg())
    frames = mediapy.read_video(out / "video.mp4")
    assert frames.shape == (10, 240, 320, 3)
    assert frames.metadata.fps == 10
    assert frames[0].std() > 10  # a scene, not a blank image
    assert np.abs(frames[0].astype(float) - frames[-1]).mean() > 0.5  # the cart and the pole moved
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + 1001  # header, then t = 0 ... 1 s at dt = 1 ms
    config = json.loads((out / "config.json").read_text())
    assert config["plant"] == "mujoco" and config["controller"] == "iansmc"
    assert sorted((out / ".nnsmc-written").read_text().split()) == sorted(
        ["config.json", "metrics.json", "trajectory.csv", "video.mp4"])


# --- 4. the notebook -----------------------------------------------------------------
def test_notebook_is_stored_without_outputs_and_runs(tmp_path):
    import nbformat
    from jupyter_client.kernelspec import KernelSpecManager
    from nbclient import NotebookClient

    KernelSpecManager().get_kernel_spec("python3")  # the venv's ipykernel provides it
    nb = nbformat.read(EXAMPLES / "two_plants.ipynb", as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.outputs == [] and c.execution_count is None for c in code)

    nb.cells.append(nbformat.v4.new_code_cell("import sys; print(sys.executable)"))
    NotebookClient(nb, timeout=180, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    texts = ["".join(o.get("text", "") for o in c.outputs if o.output_type == "stream") for c in nb.cells
             if c.cell_type == "code"]
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    assert Path(texts[-1].strip()).resolve() == Path(sys.executable).resolve()  # the kernel is this interpreter
    assert any("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    agreement = texts[-2]
    values = [float(v) for v in re.findall(r"(?:y|y_dot|theta|theta_dot) ([0-9.]+e[-+][0-9]+)", agreement)]
    assert len(values) == 4 and max(values) < 1e-6, agreement  # the two plants agree (measured ~1e-11)
    table = texts[1]
    assert re.search(r"diverged\s+False\s+False", table), table
    assert list(tmp_path.iterdir()) == []  # the notebook writes no files
