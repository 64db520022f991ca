"""Defaults, recorded runs and what a video draws: :class:`RunRecord`, :class:`VideoSettings`, :class:`Job`."""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ... import outputs
from ...errors import InputError
from .. import gl
from .camera import Extent, model_extent, run_extent


# --- defaults (one place) -----------------------------------------------------------
WIDTH, HEIGHT, FPS = 640, 480, 30.0
CAMERA = "wide"  # fixed, frames the whole run (.camera); also "free" (follows the cart) and the model's "track"
SAMPLES = 0  # multisample anti-aliasing of videos (the twin says 4): see the module docstring
SHADOWS = True  # the sun's shadows (about half of a frame's time on llvmpipe; reproduce's videos leave them out)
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
    def from_dir(cls, path: str | Path, trajectory: tuple[Sequence[str], np.ndarray] | None = None) -> "RunRecord":
        """Read ``trajectory.csv``, ``config.json`` (and ``metrics.json`` if present) of ``nnsmc run``.

        ``trajectory``: the ``(columns, rows)`` the caller already holds (the very ones the file was
        written from: it reads back to the same bits), so the file is not parsed again.
        """
        path = Path(path)
        if not path.is_dir():
            raise InputError(f"run directory not found: {path}")
        columns, data = (tuple(trajectory[0]), np.asarray(trajectory[1], dtype=float)) if trajectory is not None \
            else outputs.read_trajectory(path / "trajectory.csv")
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

    @property
    def system(self) -> str:
        """The run's system (``config.json``'s ``system``; runs written before the family: the cart-pendulum)."""
        from ... import systems

        name = self.config.get("system", systems.DEFAULT)
        systems.get(name)  # an unknown name: one line
        return name

    def params(self) -> Any:
        """The *true* plant parameters the run was simulated with (its system's parameter class)."""
        from ... import systems

        true = self.config.get("true_plant")
        if not isinstance(true, dict):
            raise InputError(f"{self.source}: config.json has no 'true_plant' parameters")
        system = systems.get(self.system)
        try:
            return system.params_class(**{k: true[k] for k in system.params if k in true})
        except TypeError as exc:
            raise InputError(f"{self.source}: config.json's 'true_plant' is not a {system.name}'s: {exc}") from None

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
    shadows: bool = SHADOWS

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
        if not isinstance(self.shadows, bool):
            raise InputError(f"shadows = {self.shadows!r} is not allowed: it must be True or False")


REPORT_FPS = 20.0  # chosen: the frame rate of nnsmc reproduce's videos


def report_settings(panels: int = 1, **overrides: Any) -> "VideoSettings":
    """The settings of a video ``nnsmc reproduce`` writes with ``panels`` panels side by side.

    ``chosen``, for the report's time on a CPU renderer (a dozen videos; measured on llvmpipe):
    no shadows, :data:`REPORT_FPS` frames a second, 480x360 for one panel and 400x300 a panel for
    several (an 8 s 3-panel comparison: about 2 s on 2 cores, 5x less than at ``nnsmc render``'s
    defaults; ``benchmarks/bench_render.py``).  ``nnsmc render`` redraws any of the
    report's runs at its own defaults (640x480, 30 fps, shadows).
    """
    size = {"width": 480, "height": 360} if panels <= 1 else {"width": 400, "height": 300}
    return VideoSettings(**{**size, "fps": REPORT_FPS, "shadows": False, **overrides})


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
    extent: Extent | None = None  # what the camera 'wide' frames (shared by a job's panels)
    system: str = "cartpole"  # whose twin is drawn (nnsmc.systems)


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
    shadows: bool = SHADOWS
    labels: list[str] | None = None  # (n_frames,) what each frame shows, first in its caption (a poster)

    @property
    def shape(self) -> tuple[int, int]:
        rows = math.ceil(len(self.panels) / self.cols)
        return rows * self.height, self.cols * self.width


MAX_FRAMES = 10**7  # about 3.9 days of video at 30 fps; beyond it a window is a typo, not a video


def frame_times(start: float, end: float, fps: float) -> np.ndarray:
    """Times of ``round((end - start) fps)`` frames from ``start``, one every ``1/fps`` s.

    A video of ``n`` frames at ``fps`` lasts exactly ``end - start`` seconds;
    frame ``i`` shows the run at ``start + i / fps``.
    """
    count = (end - start) * fps
    if not count <= MAX_FRAMES:  # also NaN; --end 1e308 is a window, not a video
        raise InputError(f"the time window {start:g}..{end:g} s at {fps:g} fps is {count:.3g} frames; "
                         f"at most {MAX_FRAMES:g} are allowed")
    n = int(round(count))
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


def record_extent(record: RunRecord, start: float, end: float) -> Extent:
    """The :class:`~.camera.Extent` of ``record``'s finite rows from ``start`` to ``end`` (every row if none)."""
    n = record.finite_rows()
    rows = record.data[:n]
    sel = (rows[:, 0] >= start - 1e-9) & (rows[:, 0] <= end + 1e-9)
    rows = rows[sel] if sel.any() else rows
    from ... import systems

    system = systems.get(record.system)
    pole = getattr(system.mod, "pole_length", None)
    if pole is not None:  # the cart-pendulum's closed form
        return run_extent(rows[:, 1], rows[:, 3], record.yd, pole(record.params()))
    return model_extent(system, record.params(), rows[:, 1:5], record.yd)


def make_panel(record: RunRecord, times: np.ndarray, title: str | None = None,
               ghost: RunRecord | None = None, window: tuple[float, float] | None = None) -> Panel:
    """The panel of ``record`` at ``times``; ``window``: the time span its camera frames (default: ``times``'s)."""
    states, u, ended = sample(record, times)
    lo, hi = window if window is not None else (float(np.min(times)), float(np.max(times)))
    ghost_panel = make_panel(ghost, times, title=ghost.plant, window=(lo, hi)) if ghost is not None else None
    extent = record_extent(record, lo, hi)
    if ghost_panel is not None and ghost_panel.extent is not None:
        extent = extent.union(ghost_panel.extent)
    return Panel(params=asdict(record.params()), system=record.system, dt=record.dt, yd=record.yd, states=states, u=u,
                 ended=ended, title=title or record.title(), t_end=record.t_end, note=_note(record),
                 ghost=ghost_panel, end_stops=_end_stops(record), contact=sample_column(record, times, "contact_force"),
                 extent=extent)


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
    kinds = sorted({r.system for r in list(records) + ([ghost] if ghost is not None else [])})
    if len(kinds) > 1:  # one framing and one GL context serve a job's panels: one twin
        raise InputError(f"the runs are of different systems ({', '.join(kinds)}): render each system's runs apart")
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
    window = (min(start, float(times.min())), max(end, float(times.max())))
    panels = [make_panel(r, times, title=titles[i], ghost=ghost, window=window) for i, r in enumerate(records)]
    shared = panels[0].extent
    for p in panels[1:]:  # one framing for every panel, so that positions compare across panels
        shared = shared.union(p.extent)
    for p in panels:
        p.extent = shared
    n = len(panels)
    cols = n if n <= 3 else math.ceil(math.sqrt(n))
    u_ref = force_reference(list(records) + ([ghost] if ghost is not None else []), start, max(end, start))
    return Job(panels=panels, times=times, width=settings.width, height=settings.height,
               camera=settings.camera, u_ref=u_ref, fps=float(settings.fps), cols=cols, samples=settings.samples,
               shadows=settings.shadows)


