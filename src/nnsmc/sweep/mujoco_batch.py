"""Many MuJoCo twins stepped together, one model and one ``MjData`` per sampled plant.

Each trial's model is compiled by :func:`nnsmc.plants.mujoco_model.build_model`
from its true parameters, exactly as ``nnsmc run --plant mujoco`` compiles its
one model.  MuJoCo's ``mj_step`` is called from compiled code
(:mod:`nnsmc.plants.mujoco_native`), which also runs whole stretches of the
closed loop; :func:`nnsmc.sweep.engine.run_trials` splits a chunk into small
groups, one plant each, that its threads share.

**Disturbances** are those of ``nnsmc run --plant mujoco``, exactly: every
trial's data holds its scenario in ``userdata``, and the one compiled
``mjcb_passive`` of :mod:`nnsmc.plants.mujoco_disturbance` adds ``M(q) a`` at
each RK4 stage, at the stage times ``k dt + (0, dt/2, dt/2, dt)`` (the loop
writes ``time = k dt`` with the force).  A disturbed trial therefore steps the
arithmetic of its ``--index`` replay (docs/sweeps.md gives the measured agreement).

A trial whose simulation MuJoCo resets (time does not advance; the single
plant's rule) fails with the same message as :class:`MujocoPlant`.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import systems
from ..model import CartPoleParams
from ..scenarios import Scenario
from ..plants.mujoco_disturbance import N_USERDATA, ensure_installed
from ..plants.mujoco_disturbance import userdata as disturbance_userdata
from ..kernels import BAD_FORCE, TIME_STUCK, mujoco_prepare, run_steps, step_all, time_advanced
from ..plants.analytic import stretch_law
from ..plants.mujoco_native import mujoco_functions, mujoco_library, warning_counts

Arr = np.ndarray


_LEAN: dict[str, Path] = {}  # per system
_LEAN_LOCK = threading.Lock()  # the MuJoCo groups of a chunk build their models in threads at once


def lean_model_path(system: str = "cartpole") -> Path:
    """The twin's MJCF (of ``system``) without its floor texture, written once per process (thread-safe).

    The texture (a 512 x 512 checker, 0.77 MB per compiled model) is the only
    large part of a model and plays no part in the dynamics; without it a
    256-trial chunk holds ~40 MB of models instead of ~260 MB.  Everything
    else (bodies, joints, inertials, options, actuator) is the file itself, so
    the batch steps the very model ``nnsmc run`` steps (the tests compare
    trajectories bit for bit).
    """
    with _LEAN_LOCK:
        if system in _LEAN and _LEAN[system].is_file():
            return _LEAN[system]
        import atexit
        import shutil
        import tempfile
        import xml.etree.ElementTree as ET

        from ..plants.mujoco_model import model_path

        tree = ET.parse(model_path(system))
        for asset in tree.getroot().iter("asset"):
            for tex in list(asset.findall("texture")):
                asset.remove(tex)
        for mat in tree.getroot().iter("material"):
            mat.attrib.pop("texture", None)
            mat.attrib.pop("texrepeat", None)
        tmp = Path(tempfile.mkdtemp(prefix="nnsmc-lean-"))
        atexit.register(shutil.rmtree, tmp, True)
        path = tmp / f"{system}_lean.xml"
        tree.write(tmp / "partial.xml")
        (tmp / "partial.xml").replace(path)  # complete before anyone sees it
        _LEAN[system] = path
        return path


_LEAN_SPEC: dict[str, tuple[Path, object]] = {}


def lean_model_spec(system: str = "cartpole"):
    """A fresh copy of the lean MJCF, parsed once per process (thread-safe: copied under the lock).

    Parsing the file took about as long as compiling it (~0.4 ms each per model);
    a copy takes ~0.02 ms.
    """
    path = lean_model_path(system)
    with _LEAN_LOCK:
        if system not in _LEAN_SPEC or _LEAN_SPEC[system][0] != path:
            from ..plants.mujoco_model import load_spec

            _LEAN_SPEC[system] = (path, load_spec(path))
        return _LEAN_SPEC[system][1].copy()


def release_memory() -> None:
    """Give freed heap back to the system (glibc keeps it after the models of a chunk are freed)."""
    import ctypes
    import ctypes.util

    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


class BatchMujocoPlant:
    """The plant protocol of :mod:`nnsmc.sweep.engine`: one ``MjData`` per trial, stepped from compiled code.

    Every trial has its own model and data; :func:`nnsmc.kernels.step_all`
    calls MuJoCo's ``mj_step`` on each (the trajectory is ``nnsmc run``'s, bit for bit: tested), and
    :meth:`fast_forward` runs whole steps of the engine's loop in compiled code
    (:func:`nnsmc.kernels.run_steps`).

    Parameters
    ----------
    params, scenarios : sequences, one per trial
        True plant and disturbances.
    x0 : (N, 4) array
        Initial states ``(y, y_dot, theta, theta_dot)``.
    dt, yd : float
        Time step and target (the target only moves the visual marker).

    A plant is stepped by one thread at a time; the engine runs groups of trials,
    one plant each, on its threads.
    """

    name = "mujoco"

    def __init__(self, params: Sequence[CartPoleParams], scenarios: Sequence[Scenario], x0: Arr, dt: float,
                 yd: float = 2.0) -> None:
        import mujoco

        from ..plants.mujoco_model import build_model

        self._mujoco = mujoco
        self._fns = mujoco_functions()
        lib = self._lib = mujoco_library()
        self.dt = float(dt)
        self.models = []
        self.dp = np.zeros(0, dtype=np.int64)  # nothing to free until the data exist
        system = systems.of(params[0])
        self.qa, self.qp = system.qpos  # the actuated and the passive joint's qpos/qvel address
        lean = lean_model_path(system.name)
        for p in params:
            self.models.append(build_model(p, dt, yd, path=lean, parsed=lean_model_spec(system.name)))
        n = len(self.models)
        m0 = self.models[0]
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.spec_out = int(full)
        nstate = mujoco.mj_stateSize(m0, full)
        if (m0.nq, m0.nv, m0.nu, nstate) != (2, 2, 1, 5):  # time, qpos, qvel: the twin's layout
            raise ValueError(f"the batched MuJoCo plant needs a twin with nq = nv = 2, nu = 1; "
                             f"got nq={m0.nq}, nv={m0.nv}, nu={m0.nu}, state size {nstate}")
        self.mp = np.array([m._address for m in self.models], dtype=np.int64)
        # (an allocation failure is a MuJoCo error: its handler ends the process, plants.mujoco_native)
        self.dp = np.array([lib.mj_makeData(int(a)) for a in self.mp], dtype=np.int64)
        self._n_warning = int(mujoco.mjtWarning.mjNWARNING)
        # the disturbances: every trial's scenario in its data's userdata, one compiled callback
        self.disturbed = any(sc.active for sc in scenarios)
        if self.disturbed:
            ensure_installed()
        # rows (time, y, theta, y_dot, theta_dot) and ([time,] ctrl): MuJoCo's state layouts
        self.st = np.zeros((n, nstate))
        self.time, self.qpos, self.qvel = self.st[:, 0], self.st[:, 1:3], self.st[:, 3:5]
        bits = mujoco.mjtState
        # disturbed: time = k dt is written with the force, so the stages are the analytic plant's
        self.spec_in = int(bits.mjSTATE_TIME | bits.mjSTATE_CTRL) if self.disturbed else int(bits.mjSTATE_CTRL)
        self.cq = np.zeros((n, 2 if self.disturbed else 1))
        self.when, self.ctrl = (self.cq[:, 0:1], self.cq[:, 1:2]) if self.disturbed else (self.cq[:, 0:0], self.cq)
        x0 = np.asarray(x0, dtype=float).reshape(-1, 4)
        self.qpos[:, self.qa], self.qpos[:, self.qp] = x0[:, 0], x0[:, 2]
        self.qvel[:, self.qa], self.qvel[:, self.qp] = x0[:, 1], x0[:, 3]
        user_bit = int(bits.mjSTATE_USERDATA)
        for i, sc in enumerate(scenarios):  # the reset data at time 0, with the trial's start, then forward
            if sc.active:
                ud = np.zeros(self.models[i].nuserdata)
                lever = system.push_constants(params[i])[1] if system.pushes else 0.0
                ud[:N_USERDATA] = disturbance_userdata(sc, lever, (1.0, 0.0, self.qa, self.qp, self.qa, self.qp))
                lib.mj_setState(int(self.mp[i]), int(self.dp[i]), ud.ctypes.data, user_bit)
            row = self.st[i].ctypes.data
            lib.mj_setState(int(self.mp[i]), int(self.dp[i]), row, self.spec_out)
            lib.mj_forward(int(self.mp[i]), int(self.dp[i]))
            lib.mj_getState(int(self.mp[i]), int(self.dp[i]), row, self.spec_out)
        self.ids = np.arange(n, dtype=np.int64)
        self.all = True
        self.last_time = self.time.copy()
        self._bad = np.zeros(n, dtype=np.bool_)
        self._steps = 0
        self.n_warn = self._warning_counts()
        bad = self.n_warn > 0  # MuJoCo warned while computing the initial state
        self._fault = (bad, [self._warnings(int(s)) for s in np.flatnonzero(bad)]) if bad.any() else None

    def _warning_counts(self, rows=slice(None)) -> Arr:
        """Total warning count of the simulations ``rows``."""
        return np.array([int(warning_counts(int(a), self._n_warning).sum()) for a in self.dp[rows]], dtype=np.int64)

    def _rows(self):
        return slice(None) if self.all else self.ids

    def state(self) -> tuple[Arr, Arr, Arr, Arr]:
        r = self._rows()
        q, v = self.qpos[r].T.copy(), self.qvel[r].T.copy()  # rows contiguous
        return q[self.qa], v[self.qa], q[self.qp], v[self.qp]

    def step(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        """One step, synchronously (``trig`` is not needed here)."""
        self.step_begin(u, k)
        self.step_end()

    def step_begin(self, u: Arr, k: int, trig: tuple[Arr, Arr] | None = None) -> None:
        """Write the forces (and, disturbed, the time ``k dt``) and step."""
        mujoco_prepare(self.ids, self.all, self.ctrl, self.when, u, k * self.dt, self.disturbed)
        step_all(self._fns, self.mp, self.dp, self.ids, self.all, len(self.ids), self.cq, self.st, self.spec_in,
                 self.spec_out)

    def step_end(self) -> None:
        """Detect the trials MuJoCo reset in the step."""
        bad = self._bad[:len(self.ids)]
        ok = time_advanced(self.ids, self.all, self.time, self.last_time, bad)
        self._after_steps(1, ok, bad)

    def _after_steps(self, steps: int, ok: bool, bad: Arr) -> None:
        # MuJoCo resets a bad state (time back to 0) and counts a warning.  Every warning
        # a finite control can cause comes with a reset, so time is the per-step test and
        # the counters are read only to name the fault (and every 256 steps, to be sure).
        self._steps += steps
        if ok and self._steps % 256:
            return
        r = self._rows()
        counts = self._warning_counts(r)
        bad = bad | (counts > self.n_warn[r])
        self.n_warn[r] = counts
        if bad.any():
            sims = (np.arange(len(self.models)) if self.all else self.ids)[bad]
            self._fault = (bad, [self._warnings(int(s)) for s in sims])

    def fast_forward(self, k: int, k_last: int, ctrl, acc, u: Arr, *, th_lim: float, rail: float,
                     control_every: int) -> tuple[int, int, Arr | None]:
        """Run whole steps ``k, k+1, ...`` (at most to ``k_last``) of the engine's loop in compiled code.

        Stops where the loop needs Python: at a warning count (every 256 steps), when
        a trial may fail, or at ``k_last``.  Returns ``(k_next, how, u_pending)``:
        steps ``k .. k_next - 1`` are complete (metrics rows confirmed, ``u`` updated in
        place); ``u_pending`` is the law's output at ``k_next`` when it was not finite
        (``how`` is :data:`~nnsmc.kernels.BAD_FORCE`; the law's state has
        advanced, so the loop must use it rather than call the law again).
        """
        n = len(self.ids)
        fast = stretch_law(ctrl, acc, u, n, "MuJoCo")  # its arrays are read without the GIL, too
        k_end = min(k_last, k + 256 - self._steps % 256)
        if fast is None or k_end <= k:
            return k, -1, None
        unew = np.empty(n)
        bad = self._bad[:n]
        kind, P, scv, pcv, V1, V2, M2, A = fast
        k1, how = run_steps(self._fns, self.mp, self.dp, self.ids, self.all, self.st, self.cq, self.qpos, self.qvel,
                            self.qa, self.qp, self.time, self.ctrl, self.when, self.disturbed, self.spec_in, self.spec_out,
                            self.last_time, bad,
                            k, k_end, control_every, self.dt, th_lim, rail, u, unew,
                            kind, P, scv, pcv, V1, V2, M2, A,
                            acc.rows, acc.yd, acc.band, acc.prev, acc.s1, acc.s2, acc.u_max, acc.u_prev2, acc.tv,
                            acc.theta_max, acc.late_max, acc.late_start, acc.last_out)
        acc.rows += k1 - k
        stepped = k1 - k
        if stepped:
            self._after_steps(stepped, how != TIME_STUCK, bad)  # bad: the last step's time check
        return k1, how, (unew if how == BAD_FORCE else None)

    def fault(self) -> tuple[Arr, list[str]] | None:
        """Trials whose simulation MuJoCo reset or warned about in the last step (then cleared)."""
        f, self._fault = self._fault, None
        return f

    def _warnings(self, sim: int) -> str:
        mujoco = self._mujoco
        found = []
        counts = warning_counts(int(self.dp[sim]), self._n_warning)
        for i in range(self._n_warning):
            n = int(counts[i])
            if n:
                found.append(f"{mujoco.mjtWarning(i).name} x{n}")
        return ("MuJoCo warning: " + ", ".join(found)) if found else "MuJoCo reset the simulation"

    def take(self, keep: Arr) -> None:
        self.ids = self.ids[keep]
        self.all = len(self.ids) == len(self.models)

    def close(self) -> None:
        """Free the data, drop the state arrays and the models (the engine calls it at the end; idempotent)."""
        dp, self.dp = self.dp, np.zeros(0, dtype=np.int64)
        for a in dp.tolist():
            self._lib.mj_deleteData(a)
        self.qpos = self.qvel = self.ctrl = self.when = self.time = None  # type: ignore[assignment]
        self.st = self.cq = None  # type: ignore[assignment]
        self.mp = np.zeros(0, dtype=np.int64)
        self.models = []

    def __del__(self) -> None:  # a loop that stopped on an error never reached close()
        if len(getattr(self, "dp", ())):
            self.close()
