"""Headless video and pictures (nnsmc.report.gl, .video, .compare, ``nnsmc render``).

Rendering tests are skipped only where no headless GL library exists at all
(neither libOSMesa nor libEGL).  Videos are tiny (160x120, 10 fps, about a
second) so that the module stays quick on two cores.  When another test module
has already imported mujoco without ``MUJOCO_GL``, rendering goes to spawned
worker processes (nnsmc.report.gl.in_process_ok), which this module exercises too.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import nnsmc.cli
from nnsmc.errors import InputError, RenderError
from nnsmc.report import compare, gl, video

HAVE_GL = bool(gl.available_backends())
needs_gl = pytest.mark.skipif(not HAVE_GL, reason="no OpenGL library for headless rendering "
                                                   "(Debian packages libosmesa6 or libegl1)")
SMALL = dict(width=160, height=120, fps=10.0)


# --- backend selection (no GL needed) ----------------------------------------------
@pytest.fixture
def fake_libs(monkeypatch):
    """``fake_libs({"osmesa": False, "egl": True})``: pretend which libraries exist."""
    for name in ("MUJOCO_GL", "PYOPENGL_PLATFORM"):  # setenv first: the original is restored afterwards
        monkeypatch.setenv(name, "")
        monkeypatch.delenv(name)
    monkeypatch.setattr(gl, "_notified", False)

    def _set(present: dict[str, bool]) -> None:
        monkeypatch.setattr(gl, "library_available", lambda b: present[b])

    return _set


def test_osmesa_is_the_default(fake_libs, monkeypatch, capsys):
    fake_libs({"osmesa": True, "egl": True})
    assert gl.select_backend() == "osmesa"
    assert os.environ["MUJOCO_GL"] == "osmesa" and os.environ["PYOPENGL_PLATFORM"] == "osmesa"
    assert capsys.readouterr().err == ""


def test_egl_when_asked_or_when_osmesa_is_missing(fake_libs, capsys):
    fake_libs({"osmesa": True, "egl": True})
    assert gl.choose_backend("egl") == "egl"
    fake_libs({"osmesa": False, "egl": True})
    assert gl.choose_backend() == "egl"
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "libosmesa6" in err and "EGL" in err


def test_missing_libraries_are_named(fake_libs):
    fake_libs({"osmesa": False, "egl": False})
    with pytest.raises(RenderError, match="libosmesa6"):
        gl.choose_backend()
    with pytest.raises(RenderError, match="libegl1"):
        gl.choose_backend("egl")
    with pytest.raises(RenderError, match="libosmesa6"):
        gl.choose_backend("osmesa")
    with pytest.raises(InputError):
        gl.choose_backend("glx")


def test_user_mujoco_gl_is_respected(fake_libs, monkeypatch):
    fake_libs({"osmesa": True, "egl": True})
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert gl.select_backend() == "egl"
    assert "PYOPENGL_PLATFORM" not in os.environ  # left to the user (and to mujoco)


def test_cli_start_up_does_not_import_mujoco():
    """MUJOCO_GL is read at ``import mujoco``: the CLI must be able to choose before that."""
    code = "import sys, nnsmc.cli; nnsmc.cli.build_parser(); print(sorted(m for m in ('mujoco', 'OpenGL') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


# --- recorded runs ------------------------------------------------------------------
def _run(out, *args: str) -> None:
    status = nnsmc.cli.main(["run", "--plant", "analytic", "--out", str(out), *args])
    assert status == 0


@pytest.fixture(scope="module")
def sine_run(tmp_path_factory):
    """A 1.2 s open-loop run whose cart travels about 0.9 m (a 60 N sine)."""
    out = tmp_path_factory.mktemp("sine")
    _run(out, "--controller", "sine", "--set", "amplitude=60", "--duration", "1.2")
    return out


@pytest.fixture(scope="module")
def frames(sine_run):
    """First and last frames of the sine run seen by the fixed 'wide' camera, and a track frame."""
    rec = video.RunRecord.from_dir(sine_run)
    wide = video.make_job([rec], video.VideoSettings(camera="wide", **SMALL), times=np.array([0.0, 1.2]))
    track = video.make_job([rec], video.VideoSettings(**SMALL), times=np.array([0.6]))
    return video.render_frames(wide), video.render_frames(track)


def test_frame_times_are_exact():
    t = video.frame_times(0.0, 3.0, 30.0)
    assert len(t) == 90 and t[1] == pytest.approx(1 / 30) and t[-1] == pytest.approx(89 / 30)


def test_sample_holds_the_latest_row_and_marks_the_end(sine_run):
    rec = video.RunRecord.from_dir(sine_run)
    states, u, ended = video.sample(rec, np.array([0.0, 0.1, 5.0]))
    row = int(np.flatnonzero(np.isclose(rec.data[:, 0], 0.1))[0])
    assert np.array_equal(states[1], rec.data[row, 1:5]) and u[1] == rec.data[row, 5]
    assert list(ended) == [False, False, True]
    assert np.array_equal(states[2], rec.data[-1, 1:5])


@needs_gl
def test_a_frame_is_an_rgb_image_and_not_blank(frames):
    wide, track = frames
    for f in (*wide, *track):
        assert f.dtype == np.uint8 and f.shape == (120, 160, 3)
        assert f.std() > 15, "the frame looks blank"


def _cart_column(frame: np.ndarray) -> float:
    """Mean pixel column of the cart's blue (material 'cart', rgba 0.20 0.45 0.80) below the caption."""
    body = frame[30:].astype(int)
    r, g, b = body[..., 0], body[..., 1], body[..., 2]
    blue = (b > 140) & (b > r + 60) & (b > g + 20)
    assert blue.sum() > 10, "no cart pixels found"
    return float(np.nonzero(blue)[1].mean())


@needs_gl
def test_the_cart_moves_across_the_frames(frames, sine_run):
    (first, last), _ = frames
    rec = video.RunRecord.from_dir(sine_run)
    dy = rec.data[-1, 1] - rec.data[0, 1]
    assert dy > 0.5  # the run itself moves right
    assert _cart_column(last) - _cart_column(first) > 10, "the cart did not move to the right in the image"


@needs_gl
def test_parallel_workers_give_the_same_frames_in_order(sine_run):
    rec = video.RunRecord.from_dir(sine_run)
    job = video.make_job([rec], video.VideoSettings(camera="wide", **SMALL))  # 12 frames, 2 chunks
    one = video.render_frames(job, workers=1)
    two = video.render_frames(job, workers=2)
    assert one.shape == two.shape == (12, 120, 160, 3)
    assert np.abs(one.astype(int) - two.astype(int)).mean() < 1.0


@needs_gl
def test_one_shared_render_pool_renders_each_video_as_its_own_workers_do(sine_run):
    """``reproduce`` starts its render workers once: a worker moving on to the next video (another
    size, another camera, shadows off) draws that video, in order, as a fresh pool does."""
    from nnsmc.report.video import frames as frames_mod

    rec = video.RunRecord.from_dir(sine_run)
    jobs = [video.make_job([rec], video.VideoSettings(camera="wide", **SMALL)),
            video.make_job([rec, rec], video.VideoSettings(camera="free", width=96, height=64, fps=10.0, shadows=False))]
    alone = [video.render_frames(job, workers=2) for job in jobs]
    with video.shared_render_pool(2) as pool:
        shared = [video.render_frames(job, workers=2) for job in jobs]
        procs = list(pool._procs)
        assert frames_mod._shared is pool
    assert frames_mod._shared is None and not pool._procs  # closed with the block
    assert len(procs) == 2 and all(p.exitcode is not None for p in procs)
    for a, b in zip(alone, shared):
        assert a.shape == b.shape
        assert np.array_equal(a, b)


@needs_gl
def test_a_video_abandoned_half_way_stops_the_shared_workers_and_leaves_no_frame_file(sine_run, monkeypatch):
    import contextlib

    from nnsmc.report.video import frames as frames_mod

    made = []  # this test's frame files (other test processes may be making theirs meanwhile)
    real = frames_mod._frame_file
    monkeypatch.setattr(frames_mod, "_frame_file", lambda n: made.append(real(n)) or made[-1])
    rec = video.RunRecord.from_dir(sine_run)
    job = video.make_job([rec], video.VideoSettings(camera="wide", **SMALL))
    whole = video.render_frames(job, workers=2)
    with video.shared_render_pool(2) as pool:
        with contextlib.closing(video.iter_frames(job, workers=2)) as frames:
            first = next(frames).copy()
        assert not pool._procs  # stopped: their queued chunks are not waited for
        again = video.render_frames(job, workers=2)  # new workers
    assert np.array_equal(first, whole[0]) and np.array_equal(again, whole)
    assert len(made) == 3 and not any(os.path.exists(f) or os.path.exists(f + ".job") for f in made)


@needs_gl
def test_a_shared_render_pool_refuses_a_second_video_while_one_is_drawn(sine_run):
    import contextlib

    rec = video.RunRecord.from_dir(sine_run)
    job = video.make_job([rec], video.VideoSettings(camera="wide", **SMALL))
    with video.shared_render_pool(2):
        with contextlib.closing(video.iter_frames(job, workers=2)) as first:
            next(first)
            with pytest.raises(RenderError, match="one video at a time"):
                next(video.iter_frames(job, workers=2))


def test_frames_fall_back_to_the_temporary_directory_when_dev_shm_has_no_room(monkeypatch):
    import errno
    import tempfile

    from nnsmc.report.video import frames as frames_mod

    real = os.posix_fallocate

    def full_shm(fd, offset, length):
        if os.readlink(f"/proc/self/fd/{fd}").startswith("/dev/shm/"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, offset, length)

    monkeypatch.setattr(os, "posix_fallocate", full_shm)
    path = frames_mod._frame_file(4096)
    try:
        assert path.startswith(tempfile.gettempdir()) and os.path.getsize(path) == 4096
    finally:
        os.unlink(path)
    monkeypatch.setattr(os, "posix_fallocate", lambda *a: (_ for _ in ()).throw(OSError(errno.ENOSPC, "full")))
    with pytest.raises(RenderError, match="no room"):
        frames_mod._frame_file(4096)


@needs_gl
def test_shadows_can_be_left_out(sine_run):
    rec = video.RunRecord.from_dir(sine_run)
    t = np.array([0.5])
    lit, flat = (video.render_frames(video.make_job([rec], video.VideoSettings(shadows=s, **SMALL), times=t))[0]
                 for s in (True, False))
    # the sun's shadows of the cart and the rail: patches of floor much darker with them than without
    darker = flat.astype(int).sum(axis=2) - lit.astype(int).sum(axis=2) > 60
    assert 0.002 < darker.mean() < 0.2
    with pytest.raises(InputError, match="shadows"):
        video.VideoSettings(shadows="no").check()


@needs_gl
def test_a_written_video_reads_back(sine_run, tmp_path):
    import mediapy

    rec = video.RunRecord.from_dir(sine_run)
    out = tmp_path / "v.mp4"
    info = video.write_video(video.make_job([rec], video.VideoSettings(**SMALL)), out, workers=1)
    assert info["frames"] == 12
    mediapy.set_ffmpeg(video.find_ffmpeg())
    frames = mediapy.read_video(out)
    assert frames.shape == (12, 120, 160, 3)
    assert frames.metadata.fps == pytest.approx(10.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]  # no temporary file left


@needs_gl
def test_render_command_in_a_subprocess_exits_cleanly(sine_run, run_module, tmp_path):
    """Two workers and the parent: every renderer closed, no "Exception ignored" at exit."""
    out = tmp_path / "clip.mp4"
    proc = run_module("render", sine_run, "--out", out, "--width", 160, "--height", 120, "--fps", 10,
                      "--workers", 2, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "Exception ignored" not in proc.stderr
    assert "Traceback" not in proc.stderr
    assert out.stat().st_size > 1000
    assert "12 frames" in proc.stdout


@needs_gl
def test_poster_is_a_grid_of_its_moments(sine_run, tmp_path):
    from PIL import Image

    rec = video.RunRecord.from_dir(sine_run)
    n = len(video.poster_moments([rec])[0])  # start, largest |θ|, largest |u|, end: some may coincide
    assert 3 <= n <= 4
    out = video.write_poster(rec, tmp_path / "p.png", settings=video.VideoSettings(width=160, height=120))
    cols, rows = (2, 2) if n == 4 else (n, 1)
    with Image.open(out) as img:
        assert img.size[0] == cols * 160 + (cols - 1) * 4
        assert rows * 120 + (rows - 1) * 4 < img.size[1] < rows * 120 + (rows - 1) * 4 + 40  # a title band on top


def test_without_ffmpeg_the_error_says_how_to_get_one(sine_run, tmp_path, monkeypatch, run_cli):
    import imageio_ffmpeg

    def missing():
        raise RuntimeError("No ffmpeg exe could be found.")

    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", missing)
    with pytest.raises(RenderError, match=r"imageio-ffmpeg==0\.6\.0.*Debian package ffmpeg"):
        video.find_ffmpeg()
    status, _, err = run_cli("render", sine_run, "--out", tmp_path / "x.mp4", "--width", 160, "--height", 120)
    assert status == 1
    assert err.startswith("nnsmc: error: no ffmpeg program found") and len(err.splitlines()) == 1
    assert not (tmp_path / "x.mp4").exists()


def test_bad_render_input_is_one_line(run_cli, one_line_error, sine_run, tmp_path):
    one_line_error(*run_cli("render", tmp_path / "nothing-here"))
    one_line_error(*run_cli("render", sine_run, "--width", 161))
    one_line_error(*run_cli("render", sine_run, "--out", tmp_path / "v.avi"))
    one_line_error(*run_cli("render", "--compare", sine_run, sine_run))  # no --out
    one_line_error(*run_cli("render", sine_run, "--ghost"))


def test_ghost_needs_one_analytic_run(sine_run):
    rec = video.RunRecord.from_dir(sine_run)
    twin = video.RunRecord(rec.columns, rec.data, {**rec.config, "plant": "mujoco"}, "twin")
    solid, ghost = compare.split_ghost([rec, twin])
    assert ghost is rec and solid == [twin]
    with pytest.raises(InputError, match="exactly one analytic"):
        compare.split_ghost([twin, twin])
    with pytest.raises(InputError, match="exactly one analytic"):
        compare.split_ghost([rec, rec])


@needs_gl
def test_compare_with_ghost_draws_both_runs(sine_run, tmp_path):
    """The ghost (tinted, translucent) adds pixels of its own colour to the MuJoCo panel."""
    rec = video.RunRecord.from_dir(sine_run)
    shifted = rec.data.copy()
    shifted[:, 1] += 0.4  # the "MuJoCo run" 0.4 m ahead of its ghost
    twin = video.RunRecord(rec.columns, shifted, {**rec.config, "plant": "mujoco"}, "twin")
    settings = video.VideoSettings(**SMALL)
    t = np.array([0.0])
    plain = video.render_frames(video.make_job([twin], settings, times=t))[0]
    ghosted = video.render_frames(video.make_job([twin], settings, times=t, ghost=rec))[0]
    assert np.abs(ghosted[30:].astype(int) - plain[30:].astype(int)).sum(axis=2).max() > 60
    side = video.render_frames(video.make_job([rec, twin], settings, times=t, titles=compare.panel_titles([rec, twin])))[0]
    assert side.shape == (120, 320, 3)


@needs_gl
def test_run_with_video(tmp_path, run_cli):
    out = tmp_path / "run"
    status, stdout, err = run_cli("run", "--plant", "analytic", "--controller", "sine", "--duration", "0.5",
                                  "--out", out, "--video", tmp_path / "run.mp4")
    assert status == 0, err
    assert (tmp_path / "run.mp4").stat().st_size > 1000
    assert "15 frames" in stdout


@pytest.mark.parametrize("plant, controller", [("analytic", "iansmc"), ("mujoco", "smc-sat")])
def test_a_record_from_the_rows_in_memory_is_the_record_read_from_the_file(tmp_path, plant, controller):
    # reproduce draws its videos from the rows it holds (RunRecord.from_dir(trajectory=...)); that is
    # only the same video if trajectory.csv reads back to those very bits
    from nnsmc import outputs, resolve
    from nnsmc.runner import run

    result = run(resolve(plant=plant, controller=controller, scenario="unmatched", run_values={"duration": 0.7}))
    outputs.write_run(tmp_path, result)
    held = video.RunRecord.from_dir(tmp_path, trajectory=(result.columns, result.data))
    read = video.RunRecord.from_dir(tmp_path)
    assert held.columns == read.columns
    assert held.data.dtype == read.data.dtype and np.array_equal(held.data, read.data)
    assert held.config == read.config and held.metrics == read.metrics
