"""Headless video and pictures of recorded runs.

A frame is drawn from the *recorded* state, not by simulating again: the row
of ``trajectory.csv`` at the frame's time (the latest row not after it) is
written into ``qpos``/``qvel`` of the MJCF twin built with the run's true
parameters and target (``config.json``), ``mj_forward`` places the bodies, and
``mujoco.Renderer`` draws the scene seen by the cart-following camera
``track``.  Added to the scene: an arrow pushing the cart, its length
proportional to the force ``u`` (0.6 m at the 99th percentile of ``|u|``),
and, for comparisons, a translucent ghost of a second run.  A caption (time,
controller, scenario, plant, y, theta, u) is drawn onto the image with Pillow.

Frames are rendered in this process or, split by chunks of frame indices, in
worker processes (``spawn``), each with its own ``mujoco.Renderer``, always
closed (an unclosed one prints "Exception ignored" under OSMesa).  Videos are
H.264 MP4 written through mediapy and ffmpeg to a temporary name and renamed
when complete.

Two of the twin's visual settings are changed for speed on Mesa's software
rasteriser (llvmpipe, measured here at 640x480): floor reflection is off (with
a reflectance of 0.05 it is barely visible and draws the scene twice, about 3x
the render time), and videos are drawn without multisampling (``samples=0``,
1.7x faster; H.264 hides the difference; posters keep the twin's 4).  Shadows
are kept.

The entry points are :func:`write_video`, :func:`render_frames` and
:func:`write_poster`, driven by a :class:`Job` that :func:`make_job` builds from
:class:`RunRecord` objects (:meth:`RunRecord.from_dir`, :meth:`RunRecord.from_result`).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import io
import math
import multiprocessing
import os
import queue
import shutil
import signal
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from .. import outputs
from ..errors import InputError, RenderError
from ..model import CartPoleParams
from . import gl

# --- defaults (one place) -----------------------------------------------------------
WIDTH, HEIGHT, FPS = 640, 480, 30.0
CAMERA = "track"  # the model's cart-following camera; also "free" (follows the cart) and "wide" (fixed)
SAMPLES = 0  # multisample anti-aliasing of videos (the twin says 4): see the module docstring
MAX_WIDTH, MAX_HEIGHT = 1920, 1080  # the twin's offscreen buffer (<global offwidth offheight>)
ARROW_LENGTH = 0.6  # [m] of arrow for |u| = the run's 99th percentile of |u|
ARROW_CLIP = 1.25  # longer forces are drawn at 1.25 x ARROW_LENGTH
ARROW_RGBA = (1.0, 0.80, 0.10, 1.0)
GHOST_RGBA = (0.55, 0.85, 1.0, 0.35)
CHUNK = 8  # frames a worker renders per task
FFMPEG_HINT = "install the pip package imageio-ffmpeg==0.6.0 or the Debian package ffmpeg"


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


# --- recorded runs ------------------------------------------------------------------
@dataclass
class RunRecord:
    """One recorded run: its trajectory rows and the resolved ``config.json``."""

    columns: tuple[str, ...]
    data: np.ndarray
    config: dict[str, Any]
    source: str = ""
    metrics: dict[str, Any] | None = None

    @classmethod
    def from_dir(cls, path: str | Path) -> "RunRecord":
        """Read ``trajectory.csv``, ``config.json`` (and ``metrics.json`` if present) of ``nnsmc run``."""
        path = Path(path)
        if not path.is_dir():
            raise InputError(f"run directory not found: {path}")
        columns, data = outputs.read_trajectory(path / "trajectory.csv")
        config = outputs.read_json(path / "config.json")
        metrics = outputs.read_json(path / "metrics.json") if (path / "metrics.json").is_file() else None
        return cls(columns, data, config, str(path), metrics)

    @classmethod
    def from_result(cls, result: Any) -> "RunRecord":
        """From a :class:`nnsmc.runner.RunResult` in memory (``nnsmc run --video``)."""
        config = result.config.as_json() if result.config is not None else {}
        return cls(tuple(result.columns), np.asarray(result.data, dtype=float), config, "result", result.metrics)

    def _run_value(self, name: str, default: Any) -> Any:
        entry = self.config.get("run", {}).get(name)
        return entry.get("value", default) if isinstance(entry, dict) else default

    @property
    def dt(self) -> float:
        t = self.data[:, 0]
        return float(self._run_value("dt", t[1] - t[0] if len(t) > 1 else 0.001))

    @property
    def yd(self) -> float:
        return float(self._run_value("yd", 2.0))

    @property
    def plant(self) -> str:
        return str(self.config.get("plant", "?"))

    def params(self) -> CartPoleParams:
        """The *true* plant parameters the run was simulated with."""
        true = self.config.get("true_plant")
        if not isinstance(true, dict):
            raise InputError(f"{self.source}: config.json has no 'true_plant' parameters")
        names = ("M", "m", "L", "g", "J", "l")
        return CartPoleParams(**{k: true[k] for k in names if k in true})

    def title(self) -> str:
        """``controller · scenario · plant`` (and the mass factor and design when not default)."""
        cfg = self.config
        parts = [str(cfg.get("controller", "?")), f"scenario {cfg.get('scenario', '?')}", self.plant]
        scale = self._run_value("mass_scale", 1.0)
        if scale != 1.0:
            parts.append(f"mass x{scale:g}")
        if cfg.get("design", "default") not in ("default", None):
            parts.append(f"design {cfg['design']}")
        return " · ".join(parts)

    def finite_rows(self) -> int:
        """Number of leading rows with a finite state (a failed run ends in NaN)."""
        ok = np.isfinite(self.data[:, 1:5]).all(axis=1)
        return int(len(ok) if ok.all() else np.argmin(ok))

    @property
    def t_end(self) -> float:
        n = self.finite_rows()
        return float(self.data[n - 1, 0]) if n else 0.0


# --- what to draw -------------------------------------------------------------------
@dataclass
class VideoSettings:
    """Size, rate, camera, time window and parallelism of a video or poster."""

    width: int = WIDTH
    height: int = HEIGHT
    fps: float = FPS
    camera: str = CAMERA
    start: float | None = None  # [s] of simulated time; default: the run's first row
    end: float | None = None  # default: the last finite row of the longest run
    workers: int = field(default_factory=default_workers)
    gl: str | None = None  # "osmesa", "egl" or None (gl.select_backend's rules)
    samples: int = SAMPLES  # multisampling (0 = off; posters use 4)

    def check(self) -> None:
        for name, limit in (("width", MAX_WIDTH), ("height", MAX_HEIGHT)):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 16 or v > limit or v % 2:
                raise InputError(f"{name} = {v!r} is not allowed: it must be an even number of pixels "
                                 f"from 16 to {limit} (H.264 needs even sizes)")
        if not (isinstance(self.fps, (int, float)) and math.isfinite(self.fps) and 0 < self.fps <= 240):
            raise InputError(f"fps = {self.fps!r} is not allowed: it must be a number in (0, 240]")
        if not (isinstance(self.workers, int) and self.workers >= 1):
            raise InputError(f"workers = {self.workers!r} is not allowed: it must be an integer >= 1")
        if not self.camera:
            raise InputError("camera name is empty")
        if self.samples not in (0, 2, 4, 8):
            raise InputError(f"samples = {self.samples!r} is not allowed: it must be 0, 2, 4 or 8")


@dataclass
class Panel:
    """One view: the sampled states of a run (and optionally of a ghost run) at the job's times."""

    params: dict[str, Any]
    dt: float
    yd: float
    states: np.ndarray  # (n_frames, 4): y, y_dot, theta, theta_dot
    u: np.ndarray  # (n_frames,), NaN where the run recorded none
    ended: np.ndarray  # (n_frames,) bool: the frame is past the run's last finite row
    title: str
    t_end: float
    note: str = ""  # shown once the run has ended (e.g. why it diverged)
    ghost: "Panel | None" = None
    end_stops: float | None = None  # the run's MuJoCo end stops [m] (drawn, with their contacts)
    contact: np.ndarray | None = None  # (n_frames,) recorded end-stop contact force [N], if any


@dataclass
class Job:
    """Everything a worker needs to render frames (picklable, no MuJoCo objects)."""

    panels: list[Panel]
    times: np.ndarray  # (n_frames,) simulated time of each frame
    width: int
    height: int
    camera: str
    u_ref: float
    fps: float
    cols: int = 1
    samples: int = SAMPLES

    @property
    def shape(self) -> tuple[int, int]:
        rows = math.ceil(len(self.panels) / self.cols)
        return rows * self.height, self.cols * self.width


def frame_times(start: float, end: float, fps: float) -> np.ndarray:
    """Times of ``round((end - start) fps)`` frames from ``start``, one every ``1/fps`` s.

    A video of ``n`` frames at ``fps`` lasts exactly ``end - start`` seconds;
    frame ``i`` shows the run at ``start + i / fps``.
    """
    n = int(round((end - start) * fps))
    if n < 1:
        raise InputError(f"the time window {start:g}..{end:g} s holds no frame at {fps:g} fps")
    return start + np.arange(n) / fps


def sample(record: RunRecord, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States, forces and 'ended' flags of ``record`` at ``times`` (latest row not after each time)."""
    n = record.finite_rows()
    if n == 0:
        raise InputError(f"{record.source}: the trajectory has no finite state to draw")
    t = record.data[:n, 0]
    # row times are k dt and frame times i / fps: allow for rounding when they coincide
    k = np.clip(np.searchsorted(t, times + 1e-6 * record.dt, side="right") - 1, 0, n - 1)
    states = record.data[k, 1:5].copy()
    u = record.data[k, 5].copy()
    ended = times > t[-1] + 0.5 * record.dt
    return states, u, ended


def _end_stops(record: RunRecord) -> float | None:
    """The run's end stops (``config.json``: ``mujoco_plant.end_stops``), or None."""
    entry = record.config.get("mujoco_plant", {}).get("end_stops")
    value = entry.get("value") if isinstance(entry, dict) else None
    return float(value) if value is not None and record.plant == "mujoco" else None


def sample_column(record: RunRecord, times: np.ndarray, name: str) -> np.ndarray | None:
    """Column ``name`` of ``record`` at ``times`` (as :func:`sample`), or None if the run has none."""
    if name not in record.columns:
        return None
    n = record.finite_rows()
    t = record.data[:n, 0]
    k = np.clip(np.searchsorted(t, times + 1e-6 * record.dt, side="right") - 1, 0, max(n - 1, 0))
    return record.data[k, record.columns.index(name)].copy()


def _note(record: RunRecord) -> str:
    m = record.metrics or {}
    if m.get("diverged"):
        return f"diverged at t = {m.get('t_fail') or record.t_end:.3f} s" + (f": {m['reason']}" if m.get("reason") else "")
    return f"run ended at t = {record.t_end:.3f} s"


def make_panel(record: RunRecord, times: np.ndarray, title: str | None = None,
               ghost: RunRecord | None = None) -> Panel:
    states, u, ended = sample(record, times)
    ghost_panel = make_panel(ghost, times, title=ghost.plant) if ghost is not None else None
    return Panel(params=asdict(record.params()), dt=record.dt, yd=record.yd, states=states, u=u,
                 ended=ended, title=title or record.title(), t_end=record.t_end, note=_note(record),
                 ghost=ghost_panel, end_stops=_end_stops(record), contact=sample_column(record, times, "contact_force"))


def force_reference(records: Sequence[RunRecord], start: float, end: float) -> float:
    """99th percentile of the finite ``|u|`` of ``records`` in ``[start, end]`` (1 N if all are zero)."""
    parts = []
    for r in records:
        t, u = r.data[:, 0], r.data[:, 5]
        sel = (t >= start - 1e-12) & (t <= end + 1e-12) & np.isfinite(u)
        parts.append(np.abs(u[sel]))
    allu = np.concatenate(parts) if parts else np.zeros(0)
    ref = float(np.percentile(allu, 99)) if allu.size else 0.0
    return ref if ref > 1e-9 else 1.0


def make_job(records: Sequence[RunRecord], settings: VideoSettings | None = None, *,
             titles: Sequence[str] | None = None, ghost: RunRecord | None = None,
             times: np.ndarray | None = None) -> Job:
    """A job with one panel per record, side by side (up to 3 a row), sharing one time axis.

    ``ghost`` is drawn translucent in every panel; ``times`` overrides the
    uniform frame times (a poster).
    """
    settings = settings or VideoSettings()
    settings.check()
    if not records:
        raise InputError("no run to render")
    start = settings.start if settings.start is not None else min(float(r.data[0, 0]) for r in records)
    end = settings.end if settings.end is not None else max(r.t_end for r in records)
    if not (math.isfinite(start) and math.isfinite(end)) or start < 0:
        raise InputError(f"start = {start!r} is not allowed: it must be a finite time >= 0")
    if end <= start and times is None:
        raise InputError(f"end = {end!r} s is not after start = {start!r} s")
    if times is None:
        times = frame_times(start, end, settings.fps)
    times = np.asarray(times, dtype=float)
    titles = list(titles) if titles is not None else [r.title() for r in records]
    panels = [make_panel(r, times, title=titles[i], ghost=ghost) for i, r in enumerate(records)]
    n = len(panels)
    cols = n if n <= 3 else math.ceil(math.sqrt(n))
    u_ref = force_reference(list(records) + ([ghost] if ghost is not None else []), start, max(end, start))
    return Job(panels=panels, times=times, width=settings.width, height=settings.height,
               camera=settings.camera, u_ref=u_ref, fps=float(settings.fps), cols=cols, samples=settings.samples)


# --- captions -----------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _font(size: int) -> tuple[Any, bool]:
    """A TrueType font of ``size`` px and whether it has Greek letters (DejaVu Sans from matplotlib)."""
    from PIL import ImageFont

    spec = importlib.util.find_spec("matplotlib")
    for loc in (spec.submodule_search_locations or []) if spec else []:
        path = Path(loc) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
        if path.is_file():
            try:
                # the basic layout engine: plain left-to-right text, 25 % faster than raqm
                return ImageFont.truetype(str(path), size, layout_engine=ImageFont.Layout.BASIC), True
            except OSError:
                pass
    return ImageFont.load_default(size=size), False


_sizes: dict[tuple[int, int, int], int] = {}


def _caption_size(h: int, w: int, n_chars: int, sample_line: str) -> int:
    """Font size for an image of ``h`` x ``w``: ``h / 27`` px, smaller if the text would not fit.

    Measured once per image size and line length (in steps of 8 characters), not per frame.
    """
    key = (h, w, n_chars // 8)
    size = _sizes.get(key)
    if size is None:
        size = max(9, round(h / 27))
        font, _ = _font(size)
        chars = (n_chars // 8 + 1) * 8
        widest = font.getlength(sample_line) * chars / max(1, len(sample_line)) + 8
        if widest > w:  # a small or narrow image: shrink the text to fit its width
            size = max(6, int(size * w / widest))
        _sizes[key] = size
    return size


def draw_caption(image: np.ndarray, lines: Sequence[str], *, warn_last: bool = False) -> None:
    """Draw ``lines`` of text on a darkened band at the top of ``image`` (in place)."""
    from PIL import Image, ImageDraw

    h, w = image.shape[:2]
    greek = _font(9)[1]
    if not greek:
        lines = [ln.replace("θ", "theta") for ln in lines]
    longest = max(lines, key=len)
    size = _caption_size(h, w, len(longest), longest)
    font, _ = _font(size)
    step = round(size * 1.3)
    pad = max(2, size // 3)
    band_h = min(h, 2 * pad + step * len(lines))
    band = image[:band_h]
    band //= 3  # darken behind the text
    pil = Image.fromarray(band)
    draw = ImageDraw.Draw(pil)
    for i, line in enumerate(lines):
        color = (255, 140, 120) if (warn_last and i == len(lines) - 1) else (240, 240, 240)
        draw.text((pad + 2, pad + i * step), line, font=font, fill=color)
    band[:] = np.asarray(pil)


def _fmt(v: float, spec: str) -> str:
    if not math.isfinite(v):
        return "n/a"
    text = format(v, spec)
    return format(0.0, spec) if float(text) == 0.0 else text  # no "-0.0"


def caption_lines(panel: Panel, i: int, t: float) -> tuple[list[str], bool]:
    y, _, th, _ = panel.states[i]
    lines = [f"t = {t:5.2f} s   {panel.title}",
             f"y = {_fmt(y, '+.3f')} m   θ = {_fmt(th, '+.3f')} rad   u = {_fmt(float(panel.u[i]), '+.1f')} N"]
    if panel.ghost is not None:
        g = panel.ghost
        lines.append(f"ghost ({g.title}): y = {_fmt(g.states[i, 0], '+.3f')} m, θ = {_fmt(g.states[i, 2], '+.3f')} rad")
    if panel.contact is not None and math.isfinite(panel.contact[i]) and panel.contact[i] > 0:
        lines.append(f"end stop hit: contact force {panel.contact[i]:.0f} N")
    ended = bool(panel.ended[i])
    if ended:
        lines.append(panel.note)
    return lines, ended


# --- rendering ----------------------------------------------------------------------
class FrameRenderer:
    """Renders the frames of a :class:`Job` in this process; use as a context manager.

    One ``mujoco.Renderer`` (one GL context) serves every panel: all models are
    the same MJCF twin with edited sizes, so the scene built from one model's
    assets can show another's state (``mjv_updateScene`` with that model).
    """

    def __init__(self, job: Job) -> None:
        import mujoco  # after gl.select_backend (MUJOCO_GL is read at import)

        from ..plants.mujoco_plant import build_model

        self._mj = mujoco
        self.job = job
        self._renderer = None
        self._views = []
        for panel in job.panels:
            model = build_model(CartPoleParams(**panel.params), panel.dt, panel.yd, end_stops=panel.end_stops)
            view = {"model": model, "data": mujoco.MjData(model), "camera": self._camera(model, job.camera, panel),
                    "site": mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "force_origin"),
                    "cart_half": float(model.geom("cart").size[0])}  # the arrow's tip touches the cart
            if panel.ghost is not None:
                gm = build_model(CartPoleParams(**panel.ghost.params), panel.ghost.dt, panel.ghost.yd)
                view["ghost"] = (gm, mujoco.MjData(gm))
            self._views.append(view)
        self._option = mujoco.MjvOption()
        if any(p.end_stops is not None for p in job.panels):  # the cart-stop contacts, from mj_forward
            self._option.flags[mujoco.mjtVisFlag.mjVIS_CONTACTPOINT] = 1
        self._ghost_option = mujoco.MjvOption()
        self._ghost_option.sitegroup[:] = 0  # the ghost shows bodies, not sites
        self._pert = mujoco.MjvPerturb()
        self._buffer = np.empty((job.height, job.width, 3), dtype=np.uint8)
        self._views[0]["model"].vis.quality.offsamples = job.samples  # read when the GL context is made
        try:
            self._renderer = mujoco.Renderer(self._views[0]["model"], job.height, job.width)
        except Exception as exc:
            backend = gl.active_backend()  # what mujoco was imported with, not today's environment
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise RenderError(f"cannot create an OpenGL context with the {backend} backend: {first}; "
                              "headless rendering needs libOSMesa (Debian package libosmesa6, --gl osmesa) "
                              "or libEGL (libegl1, --gl egl)") from None
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    def _camera(self, model: Any, name: str, panel: Panel) -> Any:
        """``free``: looks at the cart from the front; ``wide``: fixed, frames the start, the
        target and the whole path; otherwise a camera of the model (``track`` follows the cart)."""
        mj = self._mj
        cam = mj.MjvCamera()
        if name in ("free", "wide"):
            cam.type = mj.mjtCamera.mjCAMERA_FREE
            cam.distance, cam.azimuth, cam.elevation = 2.4, 90.0, -8.0
            if name == "wide":
                ys = panel.states[:, 0]
                lo, hi = min(0.0, panel.yd, float(ys.min())), max(0.0, panel.yd, float(ys.max()))
                half = (hi - lo) / 2 + 0.5
                tan = math.tan(math.radians(model.vis.global_.fovy) / 2) * self.job.width / self.job.height
                cam.distance = max(2.4, half / tan)
                cam.lookat[:] = ((lo + hi) / 2, 0.0, 0.12)
            return cam
        cid = mj.mj_name2id(model, mj.mjtObj.mjOBJ_CAMERA, name)
        if cid < 0:
            known = ["free", "wide"] + [model.camera(i).name for i in range(model.ncam)]
            raise InputError(f"camera {name!r} is not in the model; known: {', '.join(known)}")
        cam.type = mj.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = cid
        return cam

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> "FrameRenderer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; callers use the context manager
        try:
            self.close()
        except Exception:
            pass

    @staticmethod
    def _set_state(mj: Any, model: Any, data: Any, x: np.ndarray) -> None:
        data.qpos[0], data.qpos[1] = x[0], x[2]
        data.qvel[0], data.qvel[1] = x[1], x[3]
        mj.mj_forward(model, data)

    def _add_arrow(self, scene: Any, origin: np.ndarray, u: float, cart_half: float) -> None:
        mj = self._mj
        if not math.isfinite(u) or scene.ngeom >= scene.maxgeom:
            return
        length = ARROW_LENGTH * max(-ARROW_CLIP, min(ARROW_CLIP, u / self.job.u_ref))
        if abs(length) < 0.01:
            return
        # drawn pushing the cart: the tip touches the face opposite to the force's direction
        tip = origin + np.array([-math.copysign(cart_half + 0.01, length), 0.0, 0.0])
        p0, p1 = tip - np.array([length, 0.0, 0.0]), tip
        geom = scene.geoms[scene.ngeom]
        mj.mjv_initGeom(geom, mj.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.array(ARROW_RGBA, dtype=np.float32))
        mj.mjv_connector(geom, mj.mjtGeom.mjGEOM_ARROW, 0.018, p0, p1)
        # MuJoCo draws an arrow over the first half of size[2] (shaft to size[2]/3, head to
        # size[2]/2; render_gl3.c and the filament renderers alike): double it to end at p1.
        geom.size[2] *= 2.0
        scene.ngeom += 1

    def render_panel(self, k: int, i: int) -> np.ndarray:
        """Panel ``k`` at frame ``i`` into the internal buffer (valid until the next call)."""
        mj = self._mj
        panel, view = self.job.panels[k], self._views[k]
        model, data, cam = view["model"], view["data"], view["camera"]
        x = panel.states[i]
        self._set_state(mj, model, data, x)
        if self.job.camera == "free":
            cam.lookat[:] = (x[0], 0.0, 0.12)
        scene = self._renderer.scene
        mj.mjv_updateScene(model, data, self._option, None, cam, mj.mjtCatBit.mjCAT_ALL, scene)
        if panel.ghost is not None:
            gm, gd = view["ghost"]
            self._set_state(mj, gm, gd, panel.ghost.states[i])
            n0 = scene.ngeom
            mj.mjv_addGeoms(gm, gd, self._ghost_option, self._pert, mj.mjtCatBit.mjCAT_DYNAMIC, scene)
            for j in range(n0, scene.ngeom):
                scene.geoms[j].rgba[:] = GHOST_RGBA
        self._add_arrow(scene, data.site_xpos[view["site"]], float(panel.u[i]), view["cart_half"])
        self._renderer.render(out=self._buffer)
        lines, warn = caption_lines(panel, i, float(self.job.times[i]))
        draw_caption(self._buffer, lines, warn_last=warn)
        return self._buffer

    def frame(self, i: int, out: np.ndarray | None = None) -> np.ndarray:
        """Frame ``i``: every panel tiled, uint8 (H, W, 3)."""
        job = self.job
        if out is None:
            out = np.zeros((*job.shape, 3), dtype=np.uint8)
        h, w = job.height, job.width
        for k in range(len(job.panels)):
            r, c = divmod(k, job.cols)
            out[r * h:(r + 1) * h, c * w:(c + 1) * w] = self.render_panel(k, i)
        return out


def _worker(job: Job, tasks: Any, results: Any, workers: int) -> None:
    """Worker process: one renderer, frames by chunks until the ``None`` sentinel."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the workers
    # llvmpipe (Mesa's software rasteriser) starts one thread per core in every context;
    # share the cores between the workers instead (read when mujoco loads the GL library).
    os.environ.setdefault("LP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // workers)))
    try:
        with FrameRenderer(job) as fr:
            while True:
                item = tasks.get()
                if item is None:
                    break
                cid, lo, hi = item
                block = np.zeros((hi - lo, *job.shape, 3), dtype=np.uint8)
                for j, i in enumerate(range(lo, hi)):
                    fr.frame(i, out=block[j])
                results.put((cid, block, None))
    except BaseException as exc:  # reported to the parent, which raises it as one line
        kind = "input" if isinstance(exc, InputError) else "render"
        message = str(exc) if isinstance(exc, (InputError, RenderError)) else f"{type(exc).__name__}: {exc}"
        results.put((-1, None, (kind, message)))


def _parallel_frames(job: Job, workers: int) -> Iterator[np.ndarray]:
    n = len(job.times)
    chunks = [(c, lo, min(lo + CHUNK, n)) for c, lo in enumerate(range(0, n, CHUNK))]
    ctx = multiprocessing.get_context("spawn")  # never fork a process that may hold a GL context
    tasks, results = ctx.Queue(), ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(job, tasks, results, workers), daemon=True, name=f"nnsmc-render-{w}")
             for w in range(workers)]
    for p in procs:
        p.start()
    submitted = consumed = 0
    pending: dict[int, np.ndarray] = {}
    finished = False
    try:
        while consumed < len(chunks):
            # keep a few chunks in flight per worker, not the whole video in memory
            while submitted < len(chunks) and submitted - consumed < 2 * workers + 1:
                tasks.put(chunks[submitted])
                submitted += 1
            if consumed in pending:
                block = pending.pop(consumed)
                consumed += 1
                yield from block
                continue
            try:
                cid, block, err = results.get(timeout=0.5)
            except queue.Empty:
                dead = [p for p in procs if p.exitcode not in (None, 0)]
                if dead:
                    raise RenderError(f"a render worker died (exit code {dead[0].exitcode})") from None
                continue
            if err is not None:
                kind, message = err
                raise (InputError if kind == "input" else RenderError)(message)
            pending[cid] = block
        for _ in procs:
            tasks.put(None)
        for p in procs:
            p.join(timeout=30)
        finished = True
    finally:
        if not finished:
            tasks.cancel_join_thread()
            for p in procs:
                if p.is_alive():
                    p.terminate()
            for p in procs:
                p.join(timeout=5)
        tasks.close()
        results.close()


def iter_frames(job: Job, workers: int = 1, backend: str | None = None) -> Iterator[np.ndarray]:
    """The frames of ``job`` in order, rendered here or by ``workers`` spawned processes.

    Rendering stays in this process when ``workers`` is 1 and this process can
    use the chosen GL backend (mujoco not imported yet, or imported with it);
    otherwise it goes to worker processes, which import mujoco afresh.
    """
    n = len(job.times)
    chosen = gl.select_backend(backend)
    workers = max(1, min(int(workers), math.ceil(n / CHUNK)))
    if workers == 1 and gl.in_process_ok(chosen):
        with FrameRenderer(job) as fr:
            for i in range(n):
                yield fr.frame(i)
        return
    yield from _parallel_frames(job, workers)


def render_frames(job: Job, workers: int = 1, backend: str | None = None) -> np.ndarray:
    """All frames of ``job`` as one uint8 array (n, H, W, 3)."""
    with contextlib.closing(iter_frames(job, workers, backend)) as frames:
        return np.stack([f.copy() for f in frames])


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


def _check_out(path: str | Path, suffix: str) -> Path:
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise InputError(f"{path}: the file name must end in {suffix}")
    if not path.parent.is_dir():
        raise InputError(f"{path}: directory {path.parent} does not exist")
    if path.is_dir():
        raise InputError(f"{path} is a directory")
    return path


def preflight(out: str | Path) -> Path:
    """Check a video path and that an ffmpeg program exists, before any long work."""
    out = _check_out(out, ".mp4")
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
        from ..outputs import publish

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
