"""Many MuJoCo twins stepped together by :mod:`mujoco.batch`, one model per sampled plant.

Each trial's model is compiled by :func:`nnsmc.plants.mujoco_plant.build_model`
from its true parameters, exactly as ``nnsmc run --plant mujoco`` compiles its
one model; :class:`mujoco.batch.Batch` (``set_models``) steps them, and the
controllers run between the steps (compiled kernels, :mod:`nnsmc.sweep.kernels`).
:func:`nnsmc.sweep.engine.run_trials` gives each thread its own single-threaded
batch.

**Disturbances.**  The single-run plant adds the scenario's accelerations
through ``mjcb_passive``, which MuJoCo calls at every RK4 stage with the stage's
state and time.  :mod:`mujoco.batch` accepts only C callbacks, so a Python
callback is not available here; the closest honest equivalent used is:

* ``d1`` (a constant acceleration of ``y``) is the x component of each model's
  gravity: uniform gravity along the slider gives the generalised force
  ``M(q) (d1, 0)`` at every stage, which is exactly what the callback adds.
  This term is therefore identical;
* the other terms (``d2`` sine, ``Δfu1``, ``Δfu2``) are evaluated once per step
  and held over its four stages, as the generalised force ``M(q) a`` with the
  twin's mass matrix, written to ``qfrc_applied``.  They are evaluated at the
  step's midpoint: time ``t_k + dt/2`` (MuJoCo's ``time``), ``y`` and ``theta``
  advanced by half a step with their velocities, ``y_dot`` by half the change
  it had over the previous step.  A start-of-step hold was tried first and
  differs from the single run by ~1e-3 (relative, final offsets); the midpoint
  by ~1e-6 for the continuous laws (docs/sweeps.md has the measured values).

A trial whose simulation MuJoCo resets (time does not advance; the single
plant's rule) fails with the same message as :class:`MujocoPlant`.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Sequence

import numpy as np

from ..model import CartPoleParams
from ..scenarios import Scenario
from .batch_model import BatchScenario, PlantConstants
from .kernels import mujoco_prepare, time_advanced

Arr = np.ndarray


_LEAN: Path | None = None
_LEAN_LOCK = threading.Lock()  # the MuJoCo groups of a chunk build their models in threads at once


def lean_model_path() -> Path:
    """The twin's MJCF without its floor texture, written once per process (thread-safe).

    The texture (a 512 x 512 checker, 0.77 MB per compiled model) is the only
    large part of a model and plays no part in the dynamics; without it a
    256-trial chunk holds ~40 MB of models instead of ~260 MB.  Everything
    else (bodies, joints, inertials, options, actuator) is the file itself, so
    the batch steps the very model ``nnsmc run`` steps (the tests compare
    trajectories bit for bit).
    """
    global _LEAN
    with _LEAN_LOCK:
        if _LEAN is not None and _LEAN.is_file():
            return _LEAN
        import atexit
        import shutil
        import tempfile
        import xml.etree.ElementTree as ET

        from ..plants.mujoco_plant import model_path

        tree = ET.parse(model_path())
        for asset in tree.getroot().iter("asset"):
            for tex in list(asset.findall("texture")):
                asset.remove(tex)
        for mat in tree.getroot().iter("material"):
            mat.attrib.pop("texture", None)
            mat.attrib.pop("texrepeat", None)
        tmp = Path(tempfile.mkdtemp(prefix="nnsmc-lean-"))
        atexit.register(shutil.rmtree, tmp, True)
        path = tmp / "cartpole_lean.xml"
        tree.write(tmp / "partial.xml")
        (tmp / "partial.xml").replace(path)  # complete before anyone sees it
        _LEAN = path
        return _LEAN


def release_memory() -> None:
    """Give freed heap back to the system (glibc keeps it after the models of a chunk are freed)."""
    import ctypes
    import ctypes.util

    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


class BatchMujocoPlant:
    """The plant protocol of :mod:`nnsmc.sweep.engine` over a :class:`mujoco.batch.Batch`.

    Parameters
    ----------
    params, scenarios : sequences, one per trial
        True plant and disturbances.
    x0 : (N, 4) array
        Initial states ``(y, y_dot, theta, theta_dot)``.
    dt, yd : float
        Time step and target (the target only moves the visual marker).
    nthread : int
        Threads of the batch (including the caller's).
    """

    name = "mujoco"

    def __init__(self, params: Sequence[CartPoleParams], scenarios: Sequence[Scenario], x0: Arr, dt: float,
                 yd: float = 2.0, nthread: int = 1) -> None:
        import mujoco
        from mujoco import batch as mjb

        from ..plants.mujoco_plant import POINT_INERTIA, build_model

        self._mujoco = mujoco
        self.dt = float(dt)
        self.models = []
        lean = lean_model_path()
        for p, sc in zip(params, scenarios):
            model = build_model(p, dt, yd, path=lean)
            model.opt.gravity[0] = sc.d1  # d1 on y_ddot, exact at every stage (module docstring)
            self.models.append(model)
        n = len(self.models)
        self.batch = mjb.Batch(self.models[0], n, nthread=max(1, int(nthread)))
        self.batch.set_models(self.models)
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        b = self.batch
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.qfrc = b.bind("qfrc_applied")
        self.time = b.bind("time")
        x0 = np.asarray(x0, dtype=float).reshape(-1, 4)
        self.qpos[:, 0], self.qpos[:, 1] = x0[:, 0], x0[:, 2]
        self.qvel[:, 0], self.qvel[:, 1] = x0[:, 1], x0[:, 3]
        b.forward()
        self.scen = BatchScenario(scenarios)
        sc = self.scen
        self.disturbed = sc.use_d2 or sc.use_fu1 or sc.use_fu2  # d1 is in the gravity
        self.yv_prev = np.zeros(n)  # y_dot of the previous step (mujoco_prepare keeps it)
        # the twin's mass matrix: [[M+m, ml cos], [ml cos, J' + m l^2]] with MuJoCo's tiny J' for J = 0
        pc = PlantConstants.of(params)
        self.Mm = pc.M + pc.m
        self.ml = pc.ml
        self.I = np.where(pc.J > 0, pc.J, POINT_INERTIA) + pc.ml * pc.lc
        self.ids = np.arange(n, dtype=np.int32)
        self.all = True
        self.last_time = self.time.copy()
        self._steps = 0
        self.n_warn = self._warning_counts()
        bad = self.n_warn > 0  # MuJoCo warned while computing the initial state
        self._fault = (bad, [self._warnings(int(s)) for s in np.flatnonzero(bad)]) if bad.any() else None

    def _warning_counts(self) -> Arr:
        return self.batch.warning[:, :, 1].sum(axis=1)  # mjWarningStat: (lastinfo, number)

    def _rows(self):
        return slice(None) if self.all else self.ids

    def state(self) -> tuple[Arr, Arr, Arr, Arr]:
        r = self._rows()
        q, v = self.qpos[r].T.copy(), self.qvel[r].T.copy()  # rows contiguous
        return q[0], v[0], q[1], v[1]

    def step(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        """One step, synchronously (``trig`` is not needed here)."""
        self.step_begin(u, k)
        self.step_end()

    def _prepare(self, u: Arr, k: int) -> None:
        sc = self.scen
        mujoco_prepare(self.ids, self.all, self.qpos, self.qvel, self.ctrl, self.qfrc, self.time, u, self.yv_prev,
                       k == 0, self.dt, sc.values, self.Mm, self.ml, self.I, self.disturbed, sc.use_fu1, sc.use_d2,
                       sc.use_fu2)

    def step_begin(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        """Write the controls and disturbances and step."""
        self._prepare(u, k)
        self.batch.step(None if self.all else self.ids)

    def step_end(self) -> None:
        """Detect the trials MuJoCo reset in the step."""
        # MuJoCo resets a bad state (time back to 0) and counts a warning.  Every warning
        # a finite control can cause comes with a reset, so time is the per-step test and
        # the counters are read only to name the fault (and every 256 steps, to be sure).
        bad = np.empty(len(self.ids), dtype=np.bool_)
        ok = time_advanced(self.ids, self.all, self.time, self.last_time, bad)
        self._steps += 1
        if ok and self._steps % 256:
            return
        r = self._rows()
        counts = self._warning_counts()[r]
        bad |= counts > self.n_warn[r]
        self.n_warn[r] = counts
        if bad.any():
            sims = (np.arange(len(self.models)) if self.all else self.ids)[bad]
            self._fault = (bad, [self._warnings(int(s)) for s in sims])

    def fault(self) -> tuple[Arr, list[str]] | None:
        """Trials whose simulation MuJoCo reset or warned about in the last step (then cleared)."""
        f, self._fault = self._fault, None
        return f

    def _warnings(self, sim: int) -> str:
        mujoco = self._mujoco
        found = []
        for i in range(int(mujoco.mjtWarning.mjNWARNING)):
            n = int(self.batch.warning[sim, i, 1])  # mjWarningStat: (lastinfo, number)
            if n:
                found.append(f"{mujoco.mjtWarning(i).name} x{n}")
        return ("MuJoCo warning: " + ", ".join(found)) if found else "MuJoCo reset the simulation"

    def take(self, keep: Arr) -> None:
        self.ids = self.ids[keep]
        self.all = len(self.ids) == len(self.models)
        self.Mm, self.ml, self.I = self.Mm[keep], self.ml[keep], self.I[keep]
        self.yv_prev = self.yv_prev[keep]
        self.scen.take(keep)

    def close(self) -> None:
        """Drop the batch, its bound arrays and the models (the engine calls it at the end)."""
        self.qpos = self.qvel = self.ctrl = self.qfrc = self.time = None  # type: ignore[assignment]
        self.batch = None
        self.models = []
