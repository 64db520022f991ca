"""Rendering frames: :class:`FrameRenderer` in this process or in spawned worker processes."""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import pickle
import queue
import signal
import tempfile
from typing import Any, Iterator

import numpy as np

from ...errors import InputError, RenderError
from ...resources import reserve
from ... import systems
from .. import gl
from . import camera
from .captions import band_fraction, caption_line_count, caption_lines, draw_caption
from .settings import ARROW_CLIP, ARROW_LENGTH, ARROW_RGBA, CHUNK, GHOST_RGBA, Job, Panel


# --- rendering ----------------------------------------------------------------------
class FrameRenderer:
    """Renders the frames of a :class:`Job` in this process; use as a context manager.

    One ``mujoco.Renderer`` (one GL context) serves every panel: all models are
    the same MJCF twin with edited sizes, so the scene built from one model's
    assets can show another's state (``mjv_updateScene`` with that model).
    """

    def __init__(self, job: Job) -> None:
        import mujoco  # after gl.select_backend (MUJOCO_GL is read at import)

        from ...plants.mujoco_model import build_model

        self._mj = mujoco
        self.job = job
        self._renderer = None
        self._views = []
        for panel in job.panels:
            system = systems.get(panel.system)
            model = build_model(system.params_class(**panel.params), panel.dt, panel.yd, end_stops=panel.end_stops)
            cart = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "cart")
            view = {"model": model, "data": mujoco.MjData(model), "camera": self._camera(model, job.camera, panel),
                    # a force arrow where the twin has a cart (its tip touches the cart); none on a joint torque
                    "site": mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "force_origin"),
                    "cart_half": float(model.geom_size[cart][0]) if cart >= 0 else 0.0, "qpos": system.qpos}
            if panel.ghost is not None:
                gm = build_model(system.params_class(**panel.ghost.params), panel.ghost.dt, panel.ghost.yd)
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
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(job.shadows)

    def _camera(self, model: Any, name: str, panel: Panel) -> Any:
        """``wide`` (the default): fixed, frames the whole run (:mod:`.camera`); ``free``: looks at
        the cart from the front and follows it; otherwise a camera of the model (``track``
        follows the cart)."""
        mj = self._mj
        cam = mj.MjvCamera()
        if name in ("free", "wide"):
            cam.type = mj.mjtCamera.mjCAMERA_FREE
            cam.distance, cam.azimuth, cam.elevation = 2.4, 90.0, -8.0
            if name == "wide" and panel.extent is not None:
                model.vis.global_.fovy = camera.FOVY  # a free camera's field of view is the model's
                # the caption's band, at most 40 % (a tiny image's caption covers most of it anyway)
                top = min(0.4, band_fraction(self.job.height, self.job.width, caption_line_count(panel)))
                lookat, cam.distance, cam.elevation = camera.fit(panel.extent, self.job.width, self.job.height, top)
                cam.lookat[:] = lookat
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
    def _set_state(mj: Any, model: Any, data: Any, x: np.ndarray, qpos: tuple[int, int] = (0, 1)) -> None:
        a, b = qpos  # the actuated and the passive joint's addresses in the twin
        data.qpos[a], data.qpos[b] = x[0], x[2]
        data.qvel[a], data.qvel[b] = x[1], x[3]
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
        self._set_state(mj, model, data, x, view["qpos"])
        if self.job.camera == "free":
            cam.lookat[:] = (x[0], 0.0, 0.12)
        scene = self._renderer.scene
        mj.mjv_updateScene(model, data, self._option, None, cam, mj.mjtCatBit.mjCAT_ALL, scene)
        if panel.ghost is not None:
            gm, gd = view["ghost"]
            self._set_state(mj, gm, gd, panel.ghost.states[i], view["qpos"])
            n0 = scene.ngeom
            mj.mjv_addGeoms(gm, gd, self._ghost_option, self._pert, mj.mjtCatBit.mjCAT_DYNAMIC, scene)
            for j in range(n0, scene.ngeom):
                scene.geoms[j].rgba[:] = GHOST_RGBA
        if view["site"] >= 0:
            self._add_arrow(scene, data.site_xpos[view["site"]], float(panel.u[i]), view["cart_half"])
        self._renderer.render(out=self._buffer)
        label = self.job.labels[i] if self.job.labels else None
        lines, warn = caption_lines(panel, i, float(self.job.times[i]), label)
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


def _worker(tasks: Any, results: Any, workers: int) -> None:
    """Worker process: frames by chunks until the ``None`` sentinel, one renderer per job."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the workers
    # llvmpipe (Mesa's software rasteriser) starts one thread per core in every context;
    # share the cores between the workers instead (read when mujoco loads the GL library).
    os.environ.setdefault("LP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // workers)))
    key, fr, ring = None, None, None
    try:
        while True:
            item = tasks.get()
            if item is None:
                break
            job_key, path, cid, lo, hi = item
            if job_key != key:  # the next video: its job, models, GL context and frame file
                if fr is not None:
                    fr.close()
                key, fr, ring = job_key, None, None
                with open(path + ".job", "rb") as fh:
                    job = pickle.load(fh)
                fr = FrameRenderer(job)
                ring = _ring(path, job)
            block = ring[cid % len(ring)]
            for j, i in enumerate(range(lo, hi)):
                fr.frame(i, out=block[j])
            results.put((job_key, cid, None))
    except BaseException as exc:  # reported to the parent, which raises it as one line
        kind = "input" if isinstance(exc, InputError) else "render"
        message = str(exc) if isinstance(exc, (InputError, RenderError)) else f"{type(exc).__name__}: {exc}"
        results.put((key, -1, (kind, message)))
    finally:
        if fr is not None:
            fr.close()


def _ring(path: str, job: Job, slots: int | None = None) -> np.ndarray:
    """The frame file of a video mapped as ``slots`` chunks of :data:`CHUNK` frames (its size says how many)."""
    frame = job.shape[0] * job.shape[1] * 3
    if slots is None:
        slots = os.path.getsize(path) // (CHUNK * frame)
    return np.memmap(path, dtype=np.uint8, mode="r+", shape=(slots, CHUNK, *job.shape, 3))


def _frame_file(nbytes: int) -> str:
    """A new file of ``nbytes`` reserved bytes (:func:`nnsmc.resources.reserve`), in memory
    (``/dev/shm``) where it has room, else in the temporary directory."""
    shm = "/dev/shm"
    for where in ((shm,) if os.access(shm, os.W_OK) else ()) + (None,):
        fd, path = tempfile.mkstemp(prefix="nnsmc-frames-", dir=where)
        try:
            if reserve(fd, nbytes):
                return path
            os.unlink(path)
        finally:
            os.close(fd)
    raise RenderError(f"no room for the {nbytes / 2**20:.0f} MiB of frames in flight in /dev/shm "
                      f"or {tempfile.gettempdir()}")


class RenderPool:
    """Spawned render worker processes, started on first use and shared by the videos they render.

    Starting a worker (a fresh interpreter importing mujoco and nnsmc) costs about
    0.9 s here, more than the frames of a short video: a report that writes a dozen
    videos starts its workers once (:func:`shared_render_pool`).  A video abandoned
    half-way (an error, a closed generator) stops the workers; the next one starts them again.

    Frames travel through a file both sides map (a ring of chunks, in ``/dev/shm`` where it
    exists), not through a pipe: a worker draws into its chunk's slot and says so, and the
    frames this process yields are views of that slot, valid until later chunks reuse it.
    """

    def __init__(self, workers: int) -> None:
        self.workers = max(1, int(workers))
        self._procs: list[Any] = []
        self._tasks = self._results = None
        self._count = 0  # jobs rendered: a job's key, so that no stale chunk is taken for another's
        self._active = False  # a video's frames are being drawn

    def _start(self) -> None:
        ctx = multiprocessing.get_context("spawn")  # never fork a process that may hold a GL context
        self._tasks, self._results = ctx.Queue(), ctx.Queue()
        self._procs = [ctx.Process(target=_worker, args=(self._tasks, self._results, self.workers), daemon=True,
                                   name=f"nnsmc-render-{w}") for w in range(self.workers)]
        for p in self._procs:
            p.start()

    def frames(self, job: Job) -> Iterator[np.ndarray]:
        """The frames of ``job`` in order (each valid until the next few are drawn: copy one to keep it)."""
        if self._active:  # both would wait for chunks the other takes
            raise RenderError("a render pool draws one video at a time: close the other video's frames first")
        if not self._procs:
            self._start()
        self._count += 1
        key, n = self._count, len(job.times)
        inflight = 2 * self.workers + 1  # chunks being drawn or waiting: a few per worker, not the whole video
        chunks = [(lo, min(lo + CHUNK, n)) for lo in range(0, n, CHUNK)]
        slots = min(inflight + 1, len(chunks))  # chunk c in slot c % slots, reused once c is consumed
        path = _frame_file(slots * CHUNK * job.shape[0] * job.shape[1] * 3)
        submitted = consumed = 0
        done: set[int] = set()
        finished = False
        self._active = True
        try:
            with open(path + ".job", "wb") as fh:  # once, not in every chunk's task
                pickle.dump(job, fh, protocol=pickle.HIGHEST_PROTOCOL)
            ring = _ring(path, job, slots)
            while consumed < len(chunks):
                while submitted < len(chunks) and submitted - consumed < inflight:
                    self._tasks.put((key, path, submitted, *chunks[submitted]))
                    submitted += 1
                if consumed in done:
                    done.discard(consumed)
                    lo, hi = chunks[consumed]
                    block = ring[consumed % slots]
                    consumed += 1
                    yield from block[:hi - lo]
                    continue
                try:
                    got, cid, err = self._results.get(timeout=0.5)
                except queue.Empty:
                    dead = [p for p in self._procs if p.exitcode is not None]
                    if dead:
                        raise RenderError(f"a render worker died (exit code {dead[0].exitcode})") from None
                    continue
                if err is not None:
                    kind, message = err
                    raise (InputError if kind == "input" else RenderError)(message)
                if got == key:
                    done.add(cid)
            finished = True
        finally:
            self._active = False
            for f in (path, path + ".job"):
                with contextlib.suppress(OSError):
                    os.unlink(f)  # the workers' maps of the frames go with their next video
            if not finished:
                self.close(kill=True)

    def close(self, kill: bool = False) -> None:
        """Stop the workers (``kill``: at once, without waiting for their queued chunks)."""
        if not self._procs:
            return
        if kill:
            self._tasks.cancel_join_thread()
            for p in self._procs:
                if p.is_alive():
                    p.terminate()
        else:
            for _ in self._procs:
                self._tasks.put(None)
        for p in self._procs:
            p.join(timeout=5 if kill else 30)
            if p.is_alive():
                p.terminate()
        self._tasks.close()
        self._results.close()
        self._procs, self._tasks, self._results = [], None, None

    def __enter__(self) -> "RenderPool":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close(kill=exc[0] is not None)


_shared: RenderPool | None = None


@contextlib.contextmanager
def shared_render_pool(workers: int) -> Iterator[RenderPool]:
    """Within the block every video rendered by worker processes uses one :class:`RenderPool` of ``workers``
    (whatever worker count the video asks for)."""
    global _shared
    outer = _shared
    with RenderPool(workers) as pool:
        _shared = pool
        try:
            yield pool
        finally:
            _shared = outer


def _parallel_frames(job: Job, workers: int) -> Iterator[np.ndarray]:
    if _shared is not None:
        yield from _shared.frames(job)
        return
    with RenderPool(workers) as pool:
        yield from pool.frames(job)


def iter_frames(job: Job, workers: int = 1, backend: str | None = None) -> Iterator[np.ndarray]:
    """The frames of ``job`` in order, rendered here or by ``workers`` spawned processes.

    Rendering stays in this process when ``workers`` is 1 and this process can
    use the chosen GL backend (mujoco not imported yet, or imported with it);
    otherwise it goes to worker processes, which import mujoco afresh (those of
    :func:`shared_render_pool` inside one).  A frame may be overwritten once later
    ones are drawn: copy it to keep it (:func:`render_frames` does).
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


