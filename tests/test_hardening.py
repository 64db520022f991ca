"""Values the validators accept must run or fail cleanly; files are replaced only with --overwrite (issue 16).

Each test is one of the failures an adversarial pass found, as it was found.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nnsmc import outputs, resolve


def _strict(text: str):
    """json.loads that refuses NaN and Infinity, as strict parsers do."""
    def bad(name):
        raise ValueError(f"bare {name} in JSON")

    return json.loads(text, parse_constant=bad)


def test_check_surface_with_huge_gains_is_a_verdict_in_strict_json(run_cli):
    # the last: alpha2 m l underflowed to 0 in the singular angles (ZeroDivisionError; found by test_fuzz.py)
    for sets in (("c1=1e308", "c2=1e308"), ("alpha1=1e308", "alpha2=1e308"), ("c1=1e300",), ("alpha2=1e-320", "m=1e-12")):
        args = [a for s in sets for a in ("--set", s)]
        status, out, err = run_cli("check-surface", *args, "--json")
        assert status == 1, err  # a surface that is not admissible: the verdict, exit 1
        verdict = _strict(out)
        assert verdict["stable"] is False and verdict["reason"]
        assert "Traceback" not in err and "Warning" not in err


def test_every_json_the_package_writes_is_strict(tmp_path):
    path = outputs.write_json(tmp_path / "m.json", {"a": math.nan, "b": [math.inf, -math.inf, 1.5]})
    assert _strict(path.read_text()) == {"a": None, "b": [None, None, 1.5]}
    assert _strict(outputs.dumps({"x": float("nan")})) == {"x": None}


def test_a_negative_seed_is_refused_before_any_work(run_cli, tmp_path):
    for cmd in (("crosscheck", "--out", tmp_path / "cc"), ("reproduce", "--out", tmp_path / "rp")):
        status, _, err = run_cli(*cmd, "--seed", "-1")
        assert status == 2 and "--seed" in err and ("out of range" in err or ">= 0" in err)
        assert not (tmp_path / "cc").exists() and not (tmp_path / "rp").exists()


def test_config_that_is_a_directory_or_has_a_byte_order_mark(run_cli, tmp_path):
    (tmp_path / "cfg").mkdir()
    status, _, err = run_cli("run", "--config", tmp_path / "cfg", "--out", tmp_path / "r0")
    assert status == 2 and "is a directory" in err and "not found" not in err
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b'\xef\xbb\xbfcontroller = "smc-sat"\nduration = 0.1\n')
    status, out, err = run_cli("run", "--config", bom, "--out", tmp_path / "r1")
    assert status == 0, err
    assert _strict((tmp_path / "r1" / "config.json").read_text())["controller"] == "smc-sat"


def test_a_huge_vector_is_not_echoed_whole(run_cli, tmp_path):
    status, _, err = run_cli("run", "--x0", ",".join(["0.1"] * 200_000), "--out", tmp_path / "r")
    assert status == 2 and "x0" in err and len(err) < 300, err[:400]


def test_crosscheck_into_a_non_empty_directory_needs_overwrite(run_cli, tmp_path):
    out = tmp_path / "cc"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    status, _, err = run_cli("crosscheck", "--out", out)
    assert status == 2 and "--overwrite" in err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_run_overwrite_leaves_nothing_stale_and_keeps_the_users_files(run_cli, tmp_path):
    out = tmp_path / "r"
    status, _, err = run_cli("run", "--controller", "smc-sat", "--duration", "0.2", "--out", out,
                             "--video", out / "video.mp4")
    if status != 0 and "OpenGL" in err:
        pytest.skip(f"no headless OpenGL here: {err.strip()}")
    assert status == 0, err
    assert (out / "video.mp4").is_file()
    (out / "mine.txt").write_text("the user's")
    status, _, err = run_cli("run", "--controller", "smc-sat", "--duration", "0.2", "--out", out, "--overwrite")
    assert status == 0, err
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["config.json", "metrics.json", "mine.txt", "trajectory.csv"]  # no stale video.mp4


def test_render_replaces_an_existing_file_only_with_overwrite(run_cli, tmp_path):
    run_dir = tmp_path / "r"
    assert run_cli("run", "--controller", "smc-sat", "--duration", "0.2", "--out", run_dir)[0] == 0
    target = tmp_path / "v.mp4"
    target.write_bytes(b"not a video, but the user's file")
    small = ("--width", "64", "--height", "48")
    status, _, err = run_cli("render", run_dir, "--out", target, *small)
    assert status == 2 and "--overwrite" in err
    assert target.read_bytes() == b"not a video, but the user's file"
    status, _, err = run_cli("render", run_dir, "--out", target, *small, "--overwrite")
    if status != 0 and "OpenGL" in err:
        pytest.skip(f"no headless OpenGL here: {err.strip()}")
    assert status == 0, err
    assert target.read_bytes()[4:8] == b"ftyp"  # an MP4 now


def test_worker_counts_and_seeds_out_of_range_are_usage_errors(run_cli, tmp_path):
    for args in (("render", tmp_path, "--workers", "-3"),
                 ("dmc", "--seed", str(2**40))):
        status, _, err = run_cli(*args, "--out", tmp_path / "x") if args[0] != "dmc" else run_cli(*args)
        assert status == 2 and "out of range" in err, (args, err)


def test_inf_for_an_integer_in_toml_is_bad_input(run_cli, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('controller = "iansmc"\nduration = 0.1\n[params]\nrbf_nodes = inf\n')
    status, _, err = run_cli("run", "--config", cfg, "--out", tmp_path / "r")
    assert status == 2 and "rbf_nodes" in err and "finite" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("content", [bytes(range(256)) * 8, b"t,y,y_dot,theta,theta_dot,u\n"])
def test_render_of_a_binary_or_header_only_trajectory_is_bad_input(run_cli, tmp_path, content):
    assert run_cli("run", "--duration", "0.1", "--out", tmp_path / "ok")[0] == 0
    d = tmp_path / "broken"
    d.mkdir()
    (d / "trajectory.csv").write_bytes(content)
    (d / "config.json").write_text((tmp_path / "ok" / "config.json").read_text())
    status, _, err = run_cli("render", d, "--out", tmp_path / "v.mp4")
    assert status == 2 and "trajectory" in err and "internal error" not in err
    assert not (tmp_path / "v.mp4").exists()


def test_a_run_that_stops_at_t0_with_video_is_a_diverged_run_not_bad_input(run_cli, tmp_path):
    out = tmp_path / "r"
    status, stdout, err = run_cli("run", "--controller", "smc-sat", "--x0", "0,0,3,0", "--duration", "0.1",
                                  "--out", out, "--video", out / "v.mp4")
    assert status == 1, err  # it ran and diverged: exit 1, its files written
    assert (out / "trajectory.csv").is_file() and "no video" in stdout and not (out / "v.mp4").exists()


def test_sweep_report_of_a_broken_manifest_and_of_an_all_diverged_sweep(run_cli, tmp_path):
    import shutil

    out = tmp_path / "sw"
    status, _, err = run_cli("sweep", "--controller", "smc-sat", "--n", "4", "--set", "duration=0.2",
                             "--set", "rail=0.001", "--randomize", "theta0=uniform:-0.2,0.2", "--no-progress", "--out", out)
    assert status == 0, err
    status, _, err = run_cli("sweep-report", out)  # every run diverged (off its 1 mm rail within 0.05 s)
    assert status == 0 and "Warning" not in err, err
    for text in ("{}", '{"spec": 5, "digest": 3}', "[1, 2"):
        bad = tmp_path / f"bad{len(text)}"
        shutil.copytree(out, bad)
        (bad / "manifest.json").write_text(text)
        status, _, err = run_cli("sweep-report", bad)
        assert status in (1, 2) and "manifest" in err and "internal error" not in err, err


def test_the_python_api_takes_what_python_users_pass_and_names_what_it_refuses():
    import types

    import numpy as np

    from nnsmc import resolve

    assert resolve(x0=np.array([0.0, 0.0, 0.2, 0.0])).run["x0"].value == (0.0, 0.0, 0.2, 0.0)
    assert resolve(sets=types.MappingProxyType({"M": 21.0})).nominal_params().M == 21.0
    assert resolve(sets={"M": np.float64(22.0)}).nominal_params().M == 22.0
    with pytest.raises(TypeError, match="sets"):
        resolve(sets=[("M", 21.0)])
    with pytest.raises(TypeError, match="run_values"):
        resolve(run_values=0.5)
    with pytest.raises(TypeError, match="controller"):
        resolve(controller=3)
    with pytest.raises(ValueError, match="x0"):
        resolve(x0=np.zeros((2, 2)))


_BAD_CTRL = """
import math, mujoco
{before}
import nnsmc.plants.mujoco_model as mm
model = mujoco.MjModel.from_xml_path(str(mm.model_path()))
data = mujoco.MjData(model)
data.ctrl[0] = math.nan
mujoco.mj_step(model, data)
assert data.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number >= 1  # still counted, as nnsmc reads it
print("handled by", "user" if mujoco.get_mju_user_warning() is not mm._log_warning else "nnsmc")
"""


@pytest.mark.parametrize("before, who", [("", "nnsmc"), ("mujoco.set_mju_user_warning(lambda m: print('user saw', m))", "user")])
def test_mujoco_warnings_leave_no_log_file_in_the_working_directory(tmp_path, before, who):
    # MuJoCo's default handler appends every warning to ./MUJOCO_LOG.TXT; a sweep of
    # diverging trials used to leave one in the user's folder
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _BAD_CTRL.format(before=before)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert f"handled by {who}" in out.stdout
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert ("user saw" in out.stdout) == (who == "user") and "WARNING" not in out.stdout


def _limited(gib: float):
    def limit() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (int(gib * 2**30), int(gib * 2**30)))

    return limit


def test_a_run_too_long_to_hold_is_refused_before_any_work(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "nnsmc", "run", "--controller", "iansmc", "--duration", "30000",
                           "--out", str(out)], capture_output=True, text=True, timeout=120, preexec_fn=_limited(1.5))
    assert proc.returncode == 2, proc.stderr
    # 3 GiB of trajectory: too much for memory, and a spool file's map would not fit the address space
    assert "30,000,002 rows x 13 columns" in proc.stderr and "MiB of memory are available" in proc.stderr
    assert "of address space (ulimit -v)" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not out.exists()


def _spooled(monkeypatch):
    """Every trajectory from here on goes to disk (the threshold a long run crosses)."""
    from nnsmc import resources

    monkeypatch.setattr(resources, "SPOOL_BYTES", 0)
    monkeypatch.setattr(resources, "available_memory", lambda: 0)


@pytest.mark.parametrize("case", [
    dict(controller="smc-sat"),  # compiled stretches write the spool file in place
    dict(controller="iansmc", sets={"noise_theta": "1e-4"}),  # Python-stepped rows copied in
    dict(controller="smc-sat", plant="mujoco", sets={"end_stops": "1"}),  # the contact log spooled too
    dict(system="furuta", controller="swingup"),  # the swing-up's annotation read a chunk at a time
])
def test_a_spooled_run_is_the_same_bits_as_one_held_in_memory(case, monkeypatch):
    from nnsmc import runner

    kw = dict(case)
    sets = kw.pop("sets", {})
    cfg = resolve(**kw, run_values={"duration": "6"}, sets=sets)
    held = runner.run(cfg)
    _spooled(monkeypatch)
    spooled = runner.run(cfg)
    assert isinstance(spooled.data, np.memmap) and not isinstance(held.data, np.memmap)
    assert spooled.columns == held.columns and spooled.metrics == held.metrics
    assert np.array_equal(spooled.data, held.data, equal_nan=True)


@pytest.mark.parametrize("controller, sets", [("smc-sat", {}), ("iansmc", {"noise_theta": "1e-4"})])
def test_a_spooled_runs_memory_does_not_grow_with_its_duration(controller, sets, monkeypatch):
    # numpy reports its allocations to tracemalloc; a spooled trajectory is a file mapping, not one of them
    import tracemalloc

    from nnsmc import runner

    _spooled(monkeypatch)
    peaks = {}
    for duration in ("20", "200") if sets else ("40", "400"):
        cfg = resolve(controller=controller, run_values={"duration": duration}, sets=sets)
        runner.run(resolve(controller=controller, run_values={"duration": "1"}, sets=sets))  # compiled first
        tracemalloc.start()
        result = runner.run(cfg)
        peaks[duration] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    short, long = peaks.values()
    assert result.data.nbytes > 10 * 2**20 and long < result.data.nbytes / 2  # far less than the rows
    assert long < short + 2**20, peaks  # ten times the duration, the same memory (one chunk's temporaries)


def test_run_spools_beside_its_files_and_writes_the_same_trajectory(run_cli, tmp_path, monkeypatch):
    args = ("run", "--controller", "smc-sat", "--duration", "3")
    assert run_cli(*args, "--out", str(tmp_path / "held"))[0] == 0
    _spooled(monkeypatch)
    made = []
    from nnsmc import resources

    real = resources.tempfile.TemporaryFile

    def spy(*a, **kw):
        made.append(kw.get("dir"))
        return real(*a, **kw)

    monkeypatch.setattr(resources.tempfile, "TemporaryFile", spy)
    assert run_cli(*args, "--out", str(tmp_path / "spooled"))[0] == 0
    assert made == [tmp_path / "spooled"]  # the output's own disk, not a tmpfs /tmp
    for name in ("trajectory.csv", "metrics.json"):
        assert (tmp_path / "spooled" / name).read_bytes() == (tmp_path / "held" / name).read_bytes()
    assert sorted(p.name for p in (tmp_path / "spooled").iterdir()) == sorted(
        p.name for p in (tmp_path / "held").iterdir())  # the spool file has no name: nothing left behind


def test_a_run_that_fits_neither_memory_nor_disk_is_refused_naming_both(run_cli, tmp_path, monkeypatch):
    from nnsmc import resources

    monkeypatch.setattr(resources, "available_memory", lambda: 2**20)
    monkeypatch.setattr(resources, "_disk_free", lambda d: 3 * 2**20)
    status, out, err = run_cli("run", "--controller", "smc-sat", "--duration", "100", "--out", str(tmp_path / "r"))
    assert status == 2 and "100,002 rows x 9 columns" in err and "1 MiB of memory are available" in err
    assert "3 MiB free on disk" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_the_late_window_row_is_that_of_the_time_grid():
    # metrics.late_start_row finds the row without building t = arange(last) * dt (a long run's grid)
    from nnsmc.metrics import late_start_row

    rng = np.random.default_rng(0)
    for i in range(3000):
        last = int(rng.integers(0, 20)) if i % 2 else int(rng.integers(0, 300_000))
        dt = float(10 ** rng.uniform(-6, 0)) if i % 3 else float(rng.choice([1e-3, 1e-4, 5e-4, 3e-3]))
        t = np.arange(max(last, 1)) * dt
        want = int(np.argmax(t >= t[0] + 0.5 * (t[-1] - t[0]))) if last else 0
        assert late_start_row(last, dt) == want, (last, dt)


@pytest.mark.slow
def test_a_1500_s_run_completes_under_a_1_gib_address_space(tmp_path):
    # 1.5 M rows: the simulation fits; the CSV used to be formatted in memory whole (MemoryError, nothing written)
    import subprocess
    import sys

    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "nnsmc", "run", "--controller", "smc-sat", "--duration", "1500",
                           "--out", str(out)], capture_output=True, text=True, timeout=600, preexec_fn=_limited(1.0))
    assert proc.returncode == 0, proc.stderr
    with open(out / "trajectory.csv", "rb") as fh:
        n_lines = sum(chunk.count(b"\n") for chunk in iter(lambda: fh.read(1 << 20), b""))
    assert n_lines == 1 + 1_500_001
    assert json.loads((out / "metrics.json").read_text())["diverged"] is False


def test_csv_written_in_chunks_is_the_text_of_one_chunk(tmp_path, monkeypatch):
    rng = np.random.default_rng(1)
    data = rng.normal(size=(50, 4)) * 10.0 ** rng.integers(-300, 300, size=(50, 4))
    data[5, 2] = math.nan
    whole = outputs.format_csv(("t", "y", "a", "b"), data)
    monkeypatch.setattr(outputs, "CSV_CHUNK_ROWS", 7)
    outputs.write_trajectory(tmp_path / "t.csv", ("t", "y", "a", "b"), data)
    assert (tmp_path / "t.csv").read_text() == whole
    assert np.array_equal(np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1), data, equal_nan=True)


def test_python_stepped_rows_flushed_in_blocks_keep_their_bits(monkeypatch):
    # faults run every step in Python; its rows leave the list every FLUSH_MASK + 1 steps
    from nnsmc import runner

    cfg = resolve(controller="iansmc", run_values={"duration": "40"}, sets={"noise_theta": "1e-4", "gain": "0.9"})
    assert cfg.n_steps > 2 * (runner.FLUSH_MASK + 1)
    flushed = runner.run(cfg)
    monkeypatch.setattr(runner, "FLUSH_MASK", 2**40 - 1)
    whole = runner.run(cfg)
    assert flushed.data.shape == whole.data.shape and "u_cmd" in flushed.columns
    assert flushed.data.tobytes() == whole.data.tobytes()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    from nnsmc.cli import main

    out = tmp_path_factory.mktemp("short") / "run"
    assert main(["run", "--controller", "smc-sat", "--duration", "0.2", "--out", str(out)]) == 0
    return out


UNWRITABLE = "/proc/nnsmc-unwritable"  # even root cannot create files in /proc


@pytest.mark.parametrize("argv", [
    ["run", "--controller", "smc", "--duration", "0.1", "--out", UNWRITABLE],
    ["run", "--controller", "smc", "--duration", "0.1", "--out", "{tmp}/r", "--video", "/proc/v.mp4"],
    ["render", "{run}", "--out", "/proc/v.webm"],
    ["render", "{run}", "--poster", "/proc/p.png"],
    ["plot", "{run}", "--out", "/proc/p.png"],
    ["compare", "--controller", "smc", "--duration", "0.1", "--out", UNWRITABLE],
    ["tune", "--controller", "iansmc", "--out", UNWRITABLE],
    ["crosscheck", "--out", UNWRITABLE],
    ["sweep", "--controller", "smc", "--n", "4", "--out", UNWRITABLE],
    ["reproduce", "--no-video", "--out", UNWRITABLE],
])
def test_an_unwritable_output_is_refused_before_any_work(argv, short_run, tmp_path, capsys):
    from nnsmc.cli import main

    argv = [a.format(run=short_run, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    (line,) = captured.err.strip().splitlines()
    assert "/proc/" in line and ("not writable" in line or "cannot create" in line), line
    assert "wrote" not in captured.out and not (tmp_path / "r").exists()


@pytest.mark.slow
def test_reproduce_without_video_renders_no_video_in_any_section(tmp_path, monkeypatch):
    # `reproduce --no-video` once still rendered the swing-up and end-stop videos
    from functools import partial

    from nnsmc.report import compare, video
    from nnsmc.report.family import family_section
    from nnsmc.report.friction import friction_section
    from nnsmc.report.swingup import swingup_section

    def refuse(*args, **kwargs):
        raise AssertionError("a video was rendered with the videos off")

    for name in ("write_video", "render_run", "make_job", "write_poster"):
        monkeypatch.setattr(video, name, refuse)
    monkeypatch.setattr(compare, "compare_video", refuse)
    for section in (swingup_section, friction_section, partial(family_section, systems_=("crane",))):
        text, files = section(tmp_path, 1, videos=False)
        assert "videos are off (--no-video)" in text
        assert [f for f, _ in files if not f.endswith(".png")] == []
    assert not (tmp_path / "videos").exists()


def test_plot_with_a_window_reaching_1e308_is_drawn_not_an_internal_error(run_cli, tmp_path):
    # matplotlib's tick locator overflowed on an axis of 1e308 s (found by test_fuzz.py)
    assert run_cli("run", "--controller", "smc-sat", "--duration", "0.1", "--out", str(tmp_path / "a"))[0] == 0
    status, out, err = run_cli("plot", str(tmp_path / "a"), "--window=-1,1e308", "--out", str(tmp_path / "p.png"))
    assert status == 0 and err == "" and (tmp_path / "p.png").is_file(), err


def test_a_spool_file_that_finds_the_disk_full_is_a_refusal_not_a_crash(monkeypatch):
    # the spool's blocks are reserved when it is made: a mapped page on a full disk would be a SIGBUS
    import errno

    from nnsmc import resources, runner
    from nnsmc.errors import InputError

    _spooled(monkeypatch)

    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(resources.os, "posix_fallocate", full)
    with pytest.raises(InputError, match=r"MiB on disk at .* for its trajectory \(3,002 rows x 9 columns\)"):
        runner.run(resolve(controller="smc-sat", run_values={"duration": "3"}))


def test_preflight_counts_the_end_stop_contact_log_and_its_copy(monkeypatch):
    # MuJoCo's end stops add a contact log and a copy of the trajectory with its two columns after
    # the run: a disk that holds the trajectory alone must refuse such a run before it, not after
    from nnsmc import resources
    from nnsmc.errors import InputError
    from nnsmc.runner import preflight

    monkeypatch.setattr(resources, "available_memory", lambda: 2**20)
    monkeypatch.setattr(resources, "_disk_free", lambda d: 10 * 2**20)  # 100 k rows x 9 columns: 6.9 MiB
    run_values = {"duration": "100"}
    preflight(resolve(plant="mujoco", controller="smc-sat", run_values=run_values))
    with pytest.raises(InputError, match="100,002 rows x 22 columns"):
        preflight(resolve(plant="mujoco", controller="smc-sat", run_values=run_values, sets={"end_stops": "1"}))
