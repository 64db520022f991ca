"""Files: ffmpeg, MP4 videos, posters, and :func:`render_run` of a recorded run."""

from __future__ import annotations

import contextlib
import io
import math
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ... import outputs
from ...errors import InputError, RenderError
from .frames import iter_frames, render_frames
from .settings import FFMPEG_HINT, Job, RunRecord, VideoSettings, default_workers, make_job


# --- files --------------------------------------------------------------------------
def find_ffmpeg() -> str:
    """An ffmpeg program: the one on PATH, else imageio-ffmpeg's; RenderError if neither exists."""
    on_path = shutil.which("ffmpeg")
    if on_path:
        return on_path
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError, OSError):
        exe = None
    if exe and os.path.isfile(exe):
        return exe
    raise RenderError(f"no ffmpeg program found to write the video: {FFMPEG_HINT}")


def _check_out(path: str | Path, suffix: str, made: str | Path | None = None) -> Path:
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise InputError(f"{path}: the file name must end in {suffix}")
    coming = made is not None and path.parent.resolve() == Path(made).resolve()  # the command creates it first
    if not path.parent.is_dir() and not coming:
        raise InputError(f"{path}: directory {path.parent} does not exist")
    if path.is_dir():
        raise InputError(f"{path} is a directory")
    return path


def preflight(out: str | Path, made: str | Path | None = None) -> Path:
    """Check a video path and that an ffmpeg program exists, before any long work.

    ``made``: a directory the command creates before it writes the video (``run --out D
    --video D/video.mp4`` with a new ``D``).
    """
    out = _check_out(out, ".mp4", made)
    find_ffmpeg()
    return out


def write_video(job: Job, out: str | Path, *, workers: int | None = None, backend: str | None = None) -> dict[str, Any]:
    """Write the frames of ``job`` as an H.264 MP4 (yuv420p) at ``job.fps``; returns a summary.

    The file appears only when complete (temporary name, then rename).
    """
    import mediapy

    out = _check_out(out, ".mp4")
    mediapy.set_ffmpeg(find_ffmpeg())  # before rendering: fail fast
    workers = default_workers() if workers is None else workers
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=".part.mp4", dir=out.parent)
    os.close(fd)
    t0 = time.perf_counter()
    count = 0
    try:
        # x264's "veryfast" preset: 0.6x the encoding time of the default for ~10 % more bytes; the
        # quantiser is mediapy's default (which it drops once any ffmpeg_args are given).
        qp = 20 if job.shape[0] * job.shape[1] <= 640 * 480 else 28
        with mediapy.VideoWriter(tmp, shape=job.shape, fps=job.fps, codec="h264", encoded_format="yuv420p",
                                 qp=qp, ffmpeg_args=["-preset", "veryfast"]) as writer:
            with contextlib.closing(iter_frames(job, workers, backend)) as frames:
                for frame in frames:
                    writer.add_image(frame)
                    count += 1
        from ...outputs import publish

        publish(tmp, out)
    except RuntimeError as exc:  # mediapy / ffmpeg; RenderError is a RuntimeError too
        _unlink(tmp)
        if isinstance(exc, (RenderError, InputError)):
            raise
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise RenderError(f"ffmpeg could not write {out}: {first}") from None
    except BaseException:
        _unlink(tmp)
        raise
    h, w = job.shape
    return {"path": str(out), "frames": count, "width": w, "height": h, "fps": job.fps,
            "seconds": count / job.fps, "wall": time.perf_counter() - t0}


def _unlink(path: str | Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def grid(images: Sequence[np.ndarray], cols: int, gap: int = 4, background: int = 255) -> np.ndarray:
    """Tile equally sized images in rows of ``cols`` with ``gap`` pixels between them."""
    h, w = images[0].shape[:2]
    rows = math.ceil(len(images) / cols)
    out = np.full((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), background, dtype=np.uint8)
    for k, img in enumerate(images):
        r, c = divmod(k, cols)
        out[r * (h + gap):r * (h + gap) + h, c * (w + gap):c * (w + gap) + w] = img
    return out


def poster_times(record: RunRecord, n: int = 4, start: float | None = None, end: float | None = None) -> np.ndarray:
    """``n`` evenly spaced moments from ``start`` to ``end`` (default: the whole run)."""
    start = float(record.data[0, 0]) if start is None else start
    end = record.t_end if end is None else end
    return np.linspace(start, end, n)


def write_poster(record: RunRecord, out: str | Path, *, n: int = 4, cols: int = 2, times: Sequence[float] | None = None,
                 settings: VideoSettings | None = None, backend: str | None = None) -> Path:
    """A PNG grid of ``n`` moments of a run (for the README); returns the path."""
    from PIL import Image

    out = _check_out(out, ".png")
    settings = settings or VideoSettings(width=480, height=360, samples=4)
    if n < 1:
        raise InputError(f"n = {n!r} is not allowed: a poster needs at least one frame")
    times = np.asarray(times if times is not None else poster_times(record, n, settings.start, settings.end), dtype=float)
    job = make_job([record], settings, times=times)
    frames = render_frames(job, workers=1, backend=backend or settings.gl)
    buf = io.BytesIO()
    Image.fromarray(grid(list(frames), cols=min(cols, len(frames)))).save(buf, format="PNG")
    return outputs.write_atomic(out, buf.getvalue())


def render_run(source: str | Path | RunRecord, out: str | Path, settings: VideoSettings | None = None) -> dict[str, Any]:
    """Video of one run directory (or record) with the given settings."""
    record = source if isinstance(source, RunRecord) else RunRecord.from_dir(source)
    settings = settings or VideoSettings()
    job = make_job([record], settings)
    return write_video(job, out, workers=settings.workers, backend=settings.gl)


def optional_video(enabled: bool, out_dir: Path, name: str, render: Any) -> str | None:
    """``render(out_dir / "videos" / name)`` for a report section; ``None`` or why there is no video.

    Off (``reproduce --no-video``) or impossible here (no OpenGL, no ffmpeg: :class:`RenderError`),
    the section says so in its text instead of failing.
    """
    if not enabled:
        return "videos are off (--no-video)"
    try:
        (Path(out_dir) / "videos").mkdir(exist_ok=True)
        render(Path(out_dir) / "videos" / name)
    except RenderError as exc:
        return str(exc)
    return None
