"""Video rough edges (issue 15, item 5): framing, captions, posters, formats, mediapy, replays.

Each test fails on the code before the change: the cart-following default camera
(target off-screen, ~40 % black background), a caption without yd, evenly spaced
untitled posters that refused ``--compare``, MP4 only, ``mediapy.read_video``
without an ffmpeg on PATH, a replay's ``config.json`` in its own layout, and a
``render --help`` whose usage did not list ``--samples``.  Frames are tiny
(160 x 120) and runs short (1.2 s).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import nnsmc.cli
from nnsmc.errors import InputError, RenderError
from nnsmc.report import gl, video
from nnsmc.report.video import files

HAVE_GL = bool(gl.available_backends())
needs_gl = pytest.mark.skipif(not HAVE_GL, reason="no OpenGL library for headless rendering")
W, H = 160, 120
SMALL = dict(width=W, height=H, fps=10.0, workers=1)


@pytest.fixture(scope="module")
def sine_run(tmp_path_factory):
    """A 1.2 s open-loop run (60 N sine) on the analytic plant: the cart travels ~0.9 m, the target is at 2 m."""
    out = tmp_path_factory.mktemp("sine")
    status = nnsmc.cli.main(["run", "--plant", "analytic", "--controller", "sine", "--set", "amplitude=60",
                             "--duration", "1.2", "--out", str(out)])
    assert status == 0
    return out


def _colour(frame: np.ndarray, rgb: tuple[float, float, float], below: int) -> np.ndarray:
    """Mask of the pixels below row ``below`` whose hue is that of material colour ``rgb``."""
    body = frame[below:].astype(int)
    want = np.array(rgb) / max(rgb)
    norm = body / np.maximum(body.max(axis=2, keepdims=True), 1)
    return (np.abs(norm - want).max(axis=2) < 0.12) & (body.max(axis=2) > 60)


# --- framing (geometry without GL) --------------------------------------------------
def test_the_fit_puts_every_corner_in_the_frame_and_fills_its_width():
    from nnsmc.report.video import camera

    ext = camera.Extent(-0.15, 2.1, -0.25, 0.33)
    top = 0.2
    lookat, dist, tilt = camera.fit(ext, 640, 480, top)
    assert camera.ELEVATION - camera.TILT_STEP <= tilt <= camera.ELEVATION  # a 2 m move: (nearly) side-on
    assert camera._sees_floor(lookat - dist * camera._axes(tilt)[0], top, tilt, camera.FOVY)
    corners = [[x, s, z] for x in (ext.x_lo, ext.x_hi) for s in (-camera.HALF_DEPTH, camera.HALF_DEPTH)
               for z in (ext.z_lo, ext.z_hi)]
    px = camera.project(corners, lookat, dist, 640, 480, elevation=tilt)
    assert (px[:, 0] >= 0).all() and (px[:, 0] <= 640).all()
    assert (px[:, 1] >= top * 480 - 1e-6).all() and (px[:, 1] <= 480).all()  # below the caption band
    assert px[:, 0].max() - px[:, 0].min() > 0.85 * 640  # tight: the run's span fills the width
    assert px[:, 1].min() < top * 480 + 0.1 * 480  # its top just under the caption, not lower
    # a 4.5 m move: the camera steps back and looks down more, so that the floor still fills the picture
    lookat, dist, tilt = camera.fit(camera.Extent(-0.15, 4.6, -0.25, 0.33), 640, 480, top)
    assert camera.STEEPEST <= tilt < camera.ELEVATION
    assert camera._sees_floor(lookat - dist * camera._axes(tilt)[0], top, tilt, camera.FOVY)


def test_the_extent_covers_the_path_the_swing_and_the_target():
    from nnsmc.report.video import camera

    y = np.linspace(0.0, 0.9, 50)
    th = np.linspace(0.0, -0.5, 50)
    ext = camera.run_extent(y, th, 2.0, 0.3)
    assert ext.x_lo < -0.1 and ext.x_hi > 2.0  # the start's cart face and the target
    assert ext.z_lo <= camera.FLOOR_Z and ext.z_hi >= 0.3
    hanging = camera.run_extent(np.zeros(3), np.array([0.0, 2.0, np.pi]), 0.0, 0.3)
    assert hanging.z_lo < -0.3  # a pole swinging down is framed too
    far = camera.run_extent(np.array([0.0, 500.0]), np.zeros(2), 2.0, 0.3)
    assert far.x_hi == 10.0  # a run that flew off is framed on the rail


# --- framing (rendered) -------------------------------------------------------------
@pytest.fixture(scope="module")
def first_and_last(sine_run):
    rec = video.RunRecord.from_dir(sine_run)
    job = video.make_job([rec], video.VideoSettings(**SMALL), times=np.array([0.0, 1.1]))
    return video.render_frames(job)


@needs_gl
def test_the_default_camera_shows_the_cart_and_the_target_from_the_start(first_and_last):
    below = int(0.3 * H)
    for frame in first_and_last:
        assert _colour(frame, (0.20, 0.45, 0.80), below).sum() > 10, "no cart in the frame"
        assert _colour(frame, (0.20, 0.80, 0.30), below).sum() > 3, "no target marker in the frame"
    first, last = first_and_last
    cols = [np.nonzero(_colour(f, (0.20, 0.45, 0.80), below))[1].mean() for f in (first, last)]
    assert cols[1] - cols[0] > 0.2 * W, "the cart's ~0.9 m move is not visible"


@needs_gl
def test_no_dead_sky_below_the_caption(first_and_last):
    band = int(np.ceil(video.band_fraction(H, W, 3) * H)) if hasattr(video, "band_fraction") else int(0.25 * H)
    for frame in first_and_last:
        below = frame[max(band, int(0.25 * H)):]
        black = (below.max(axis=2) < 10).mean()
        assert black < 0.03, f"{black:.0%} of the picture below the caption is empty background"


# --- captions -----------------------------------------------------------------------
def test_the_caption_shows_the_target_and_the_tracking_error(sine_run):
    rec = video.RunRecord.from_dir(sine_run)
    panel = video.make_panel(rec, np.array([0.0, 1.0]))
    lines, _ = video.caption_lines(panel, 1, 1.0)
    text = "\n".join(lines)
    y = panel.states[1, 0]
    assert "yd = +2.000 m" in text
    assert f"y − yd = {y - 2.0:+.3f} m" in text


# --- posters ------------------------------------------------------------------------
def _record(theta_peak: float, u_peak: float, settle: float | None, t_end: float = 4.0) -> video.RunRecord:
    t = np.round(np.arange(0, t_end + 1e-9, 0.01), 10)
    th = 0.05 * np.exp(-((t - theta_peak) / 0.1) ** 2)
    u = 10 * np.exp(-((t - u_peak) / 0.1) ** 2)
    data = np.column_stack([t, np.minimum(t, 2.0), np.zeros_like(t), th, np.zeros_like(t), u])
    cfg = {"plant": "analytic", "controller": "smc", "scenario": "none",
           "run": {"yd": {"value": 2.0}, "dt": {"value": 0.01}},
           "true_plant": {"M": 20.0, "m": 1.8, "L": 0.3, "g": 9.81, "J": 0.0, "l": 0.3}}
    return video.RunRecord(("t", "y", "y_dot", "theta", "theta_dot", "u"), data, cfg, "synthetic",
                           {"settling_time_y": settle, "diverged": False})


def test_poster_moments_are_informative_labelled_and_distinct():
    times, labels = video.poster_moments([_record(1.0, 2.0, 3.0)])
    assert np.allclose(times, [0.0, 1.0, 2.0, 3.0])
    assert labels == ["start", "largest |θ|", "largest |u|", "settled"]
    # the largest force at the start: one tile with both labels, not two equal tiles
    times, labels = video.poster_moments([_record(1.0, 0.0, None)])
    assert np.allclose(times, [0.0, 1.0, 4.0])
    assert labels == ["start · largest |u|", "largest |θ|", "end: not settled"]
    assert np.diff(times).min() > video.MOMENT_GAP * 4.0
    # side by side: the latest settling of the runs
    times, labels = video.poster_moments([_record(1.0, 2.0, 2.5), _record(1.0, 2.0, 3.5)])
    assert times[-1] == 3.5 and labels[-1] == "settled"


@needs_gl
def test_the_poster_has_a_title_and_labelled_tiles(sine_run, tmp_path):
    from PIL import Image

    rec = video.RunRecord.from_dir(sine_run)
    out = video.write_poster(rec, tmp_path / "p.png", settings=video.VideoSettings(width=W, height=H))
    n = len(video.poster_moments([rec])[0])
    with Image.open(out) as img:
        arr = np.asarray(img.convert("RGB"))
    cols = 2 if n == 4 else n
    rows = -(-n // cols)
    band = arr.shape[0] - (rows * H + (rows - 1) * 4)
    assert arr.shape[1] == cols * W + (cols - 1) * 4
    assert 8 <= band <= H // 3, "no title band above the tiles"
    title = arr[:band]
    assert (title.max(axis=2) > 200).sum() > 30, "the title band has no text"


@needs_gl
def test_render_poster_with_compare(sine_run, tmp_path, run_cli):
    out = tmp_path / "both.png"
    status, stdout, err = run_cli("render", "--compare", sine_run, sine_run, "--poster", out,
                                  "--width", W, "--height", H, "--workers", 1)
    assert status == 0, err
    from PIL import Image

    with Image.open(out) as img:
        assert img.size[0] == 2 * round(W * 0.75 / 2) * 2  # both runs side by side in every row
    assert "wrote" in stdout


# --- formats ------------------------------------------------------------------------
def _job(sine_run):
    rec = video.RunRecord.from_dir(sine_run)
    return video.make_job([rec], video.VideoSettings(end=0.6, **SMALL))


@pytest.fixture(scope="module")
def mp4(sine_run, tmp_path_factory):
    """The sine run's first 0.6 s (6 frames) as an MP4: (path, write_video's summary)."""
    path = tmp_path_factory.mktemp("mp4") / "v.mp4"
    return path, (video.write_video(_job(sine_run), path, workers=1) if HAVE_GL else {})


@pytest.fixture(scope="module")
def videos(sine_run, mp4, tmp_path_factory):
    """The same clip as MP4, WebM and GIF: {suffix: (path, summary)}."""
    d = tmp_path_factory.mktemp("videos")
    out = {".mp4": mp4}
    for s in (".webm", ".gif"):
        out[s] = (d / f"v{s}", video.write_video(_job(sine_run), d / f"v{s}", workers=1) if HAVE_GL else {})
    return out


@needs_gl
@pytest.mark.parametrize("suffix", [".mp4", ".webm", ".gif"])
def test_each_format_reads_back(videos, suffix):
    import mediapy

    path, info = videos[suffix]
    assert info["frames"] == 6
    with open(path, "rb") as fh:
        head = fh.read(12)
    magic = {".mp4": lambda b: b[4:8] == b"ftyp", ".webm": lambda b: b[:4] == b"\x1a\x45\xdf\xa3",
             ".gif": lambda b: b[:4] == b"GIF8"}
    assert magic[suffix](head), f"{path.name} is not a {suffix} file"
    mediapy.set_ffmpeg(video.find_ffmpeg())
    frames = mediapy.read_video(path)
    assert frames.shape == (6, H, W, 3)
    assert not any(p.name.startswith(".") for p in path.parent.iterdir())  # no temporary left


def test_preflight_takes_the_three_suffixes_and_refuses_others(tmp_path, run_cli, one_line_error):
    for s in (".mp4", ".webm", ".gif", ".GIF"):
        assert video.preflight(tmp_path / f"v{s}") == tmp_path / f"v{s}"
    with pytest.raises(InputError, match=r"must end in \.mp4, \.webm or \.gif"):
        video.preflight(tmp_path / "v.avi")
    line = one_line_error(*run_cli("run", "--plant", "analytic", "--controller", "sine", "--duration", "0.2",
                                   "--out", tmp_path / "r", "--video", tmp_path / "v.mkv"))
    assert ".webm" in line and not (tmp_path / "r").exists()


def test_an_ffmpeg_without_vp9_is_named(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "_encoders", lambda ffmpeg: " V....D libx264   H.264\n V....D gif   GIF\n")
    with pytest.raises(RenderError, match="no libvpx-vp9 encoder"):
        video.preflight(tmp_path / "v.webm")
    video.preflight(tmp_path / "v.gif")


def test_the_bundled_ffmpeg_has_the_encoders():
    import imageio_ffmpeg

    listed = files._encoders(imageio_ffmpeg.get_ffmpeg_exe())
    for encoder in ("libx264", "libvpx-vp9", "gif"):
        assert f" {encoder} " in listed


@needs_gl
@pytest.mark.slow  # run --video renders with two spawned workers (~10 s here)
def test_run_with_a_webm_video(tmp_path, run_cli):
    status, stdout, err = run_cli("run", "--plant", "analytic", "--controller", "sine", "--duration", "0.3",
                                  "--out", tmp_path / "run", "--video", tmp_path / "run.webm")
    assert status == 0, err
    with open(tmp_path / "run.webm", "rb") as fh:
        assert fh.read(4) == b"\x1a\x45\xdf\xa3"


# --- mediapy after import nnsmc -----------------------------------------------------
@needs_gl
def test_mediapy_reads_our_video_after_import_nnsmc_with_a_clean_path(mp4, tmp_path):
    path, _ = mp4
    code = ("import sys, nnsmc\n"
            "assert 'mediapy' not in sys.modules, 'import nnsmc imported mediapy'\n"
            "import mediapy\n"
            f"print(mediapy.read_video({str(path)!r}).shape)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PATH", "PYTHONWARNINGS")}
    env["PATH"] = str(tmp_path)  # no ffmpeg on it
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"(6, {H}, {W}, 3)"


def test_a_user_choice_of_ffmpeg_is_kept(tmp_path):
    code = ("import mediapy\n"
            "mediapy.set_ffmpeg('/bin/true')\n"
            "import nnsmc\n"
            "print(mediapy._config.ffmpeg_name_or_path)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "/bin/true"


# --- a sweep's replay reads like a run ------------------------------------------------
def test_a_replay_config_has_the_layout_of_a_run(tmp_path, sine_run, run_cli):
    spec = tmp_path / "spec.toml"
    spec.write_text('n = 3\nseed = 1\ncontrollers = ["smc-sat"]\nscenario = "matched"\nduration = 0.2\n'
                    '[randomize]\nM = { dist = "uniform", low = 16.0, high = 24.0 }\n'
                    'theta0 = { dist = "uniform", low = -0.1, high = 0.1 }\n')
    out = tmp_path / "replay"
    status, _, err = run_cli("sweep", "--spec", spec, "--controller", "smc-sat", "--index", "1", "--out", out)
    assert status == 0, err
    cfg = json.loads((out / "config.json").read_text())
    run_cfg = json.loads((Path(sine_run) / "config.json").read_text())
    assert set(run_cfg) - {"mujoco_plant"} <= set(cfg)
    assert cfg["plant"] == "analytic" and cfg["scenario"] == "matched" and cfg["controller"] == "smc-sat"
    assert cfg["run"]["x0"]["source"] == "sampled" and cfg["run"]["x0"]["value"][2] == cfg["sweep"]["sampled"]["theta0"]
    assert cfg["true_plant"]["M"] == cfg["sweep"]["sampled"]["M"]
    rec = video.RunRecord.from_dir(out)
    assert rec.title() == "smc-sat · scenario matched · analytic"
    assert rec.params().M == cfg["sweep"]["sampled"]["M"]
    assert "batch_metrics.json" in (out / ".nnsmc-written").read_text()  # replaced by --overwrite


# --- help ---------------------------------------------------------------------------
def test_render_help_shows_samples_and_its_values(capsys):
    with pytest.raises(SystemExit):
        nnsmc.cli.main(["render", "--help"])
    text = capsys.readouterr().out
    usage = text[text.index("nnsmc render DIR"):text.index("positional arguments")]
    assert "--samples 0|2|4|8" in usage  # in the usage block, not only argparse's list
    assert ".webm" in usage and ".gif" in usage
    assert "--samples {0,2,4,8}" in text and "samples a pixel" in " ".join(text.split())
