"""Headless video and pictures of recorded runs.

A frame is drawn from the *recorded* state, not by simulating again: the row
of ``trajectory.csv`` at the frame's time (the latest row not after it) is
written into ``qpos``/``qvel`` of the MJCF twin built with the run's true
parameters and target (``config.json``), ``mj_forward`` places the bodies, and
``mujoco.Renderer`` draws the scene seen by the fixed camera ``wide``, which
frames the whole run (:mod:`.camera`).  Added to the scene: an arrow pushing the cart, its length
proportional to the force ``u`` (0.6 m at the 99th percentile of ``|u|``),
and, for comparisons, a translucent ghost of a second run.  A caption (time,
controller, scenario, plant, y, yd, y - yd, theta, u) is drawn onto the image with Pillow.

Frames are rendered in this process or, split by chunks of frame indices, in
worker processes (``spawn``), each with its own ``mujoco.Renderer``, always
closed (an unclosed one prints "Exception ignored" under OSMesa).  Videos are
H.264 MP4, VP9 WebM or GIF, as the file name's suffix says, written through
mediapy and ffmpeg to a temporary name and renamed when complete.

Two of the twin's visual settings are changed for speed on Mesa's software
rasteriser (llvmpipe, measured here at 640x480): floor reflection is off (with
a reflectance of 0.05 it is barely visible and draws the scene twice, about 3x
the render time), and videos are drawn without multisampling (``samples=0``,
1.7x faster; H.264 hides the difference; posters keep the twin's 4).  Shadows
are kept by default (``shadows=False``, ``render --no-shadows``: about 2x faster,
BENCHMARKS.md's bench_render; ``nnsmc reproduce`` draws its videos without them).

The entry points are :func:`write_video`, :func:`render_frames` and
:func:`write_poster`, driven by a :class:`Job` that :func:`make_job` builds from
:class:`RunRecord` objects (:meth:`RunRecord.from_dir`, :meth:`RunRecord.from_result`).

The package's modules, one job each: :mod:`.settings` (defaults, recorded runs,
what to draw), :mod:`.camera` (the default framing), :mod:`.captions`,
:mod:`.frames` (the renderer and its worker processes), :mod:`.files` (ffmpeg,
videos, posters) and :mod:`.mediapy_ffmpeg` (mediapy finds the same ffmpeg after
``import nnsmc``); everything is re-exported here, imported on first use, so that
``import nnsmc`` (which installs :mod:`.mediapy_ffmpeg`) stays quick.
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> submodule that defines it (imported on first access: PEP 562)
_EXPORTS = {
    **dict.fromkeys((
        "FPS", "HEIGHT", "MAX_HEIGHT", "MAX_WIDTH", "WIDTH", "ARROW_CLIP", "ARROW_LENGTH", "ARROW_RGBA",
        "CAMERA", "CHUNK", "FFMPEG_HINT", "GHOST_RGBA", "Job", "Panel", "REPORT_FPS", "RunRecord", "SAMPLES", "SHADOWS",
        "VideoSettings", "default_workers", "force_reference", "frame_times", "make_job", "make_panel",
        "record_extent", "report_settings", "sample", "sample_column"), "settings"),
    **dict.fromkeys(("Extent", "fit", "run_extent"), "camera"),
    **dict.fromkeys(("band_fraction", "caption_line_count", "caption_lines", "draw_caption", "title_band"),
                    "captions"),
    **dict.fromkeys(("FrameRenderer", "RenderPool", "iter_frames", "render_frames", "shared_render_pool"), "frames"),
    **dict.fromkeys(("FORMATS", "MOMENT_GAP", "VIDEO_SUFFIXES", "find_ffmpeg", "optional_video", "grid",
                     "poster_moments", "preflight", "render_run", "write_poster", "write_video"), "files"),
}
__all__ = sorted([*_EXPORTS, "RenderError"])


def __getattr__(name: str) -> Any:
    if name == "RenderError":
        from ...errors import RenderError

        return RenderError
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
