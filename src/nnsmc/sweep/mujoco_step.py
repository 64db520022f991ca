"""MuJoCo's own C step called from compiled code: the closed loop of a MuJoCo group without Python.

The batched MuJoCo plant (:mod:`nnsmc.sweep.mujoco_batch`) keeps one ``mjData``
per trial (made by ``mj_makeData``: no Python wrapper, which cost ~0.8 ms a
trial to build) and steps it by calling ``mj_step`` of the very ``libmujoco``
the ``mujoco`` package loaded, through its address.  Two pieces:

* :func:`step_all` writes every active trial's force (and held disturbance)
  with ``mj_setState``, calls ``mj_step`` and reads the new state back with
  ``mj_getState``: the same calls ``mujoco.batch`` makes, on the same data,
  so the trajectory is the same bits (the tests compare it with ``nnsmc run``);
* :func:`run_steps` runs whole steps of the engine's loop
  (:func:`nnsmc.sweep.engine._closed_loop`) for one group of trials: state
  checks, the control law (:func:`law`), the streaming metrics, the
  disturbances and the step, until the loop needs Python (a trial may fail, a
  warning count is due, or the run ends) and returns where it stopped.

Why: a closed loop must step every trial at every step, and between two steps
of a group the Python loop cost 60-120 µs whatever the group's size, so the
groups had to be large (128 trials per thread), and 128 models and datas do
not stay in the core's cache from one step to the next: ``mj_step`` then cost
7-13 % more than in ``mujoco.rollout``, which steps one model many times.
Without Python between the steps a group can be small (:data:`GROUP_SIZE`
trials), stays in cache, and the groups share the threads from one queue, so a
core slowed by other load no longer holds the others up (docs/sweeps.md §9).

Pointers are passed as 64-bit integers and called through
:func:`_call2` / :func:`_call4` (LLVM ``inttoptr``), so the compiled code holds
no address and numba can cache it on disk.
"""

from __future__ import annotations

import ctypes
import math
import threading
from pathlib import Path

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .kernels import (all_finite, confirm, iansmc, lqr, mujoco_prepare, nnsmc, sincos, smc, state_ok, stsmc,
                      time_advanced)

_JIT = dict(cache=True, nogil=True, error_model="numpy")

# how run_steps stopped (the engine's loop goes on from there)
RANGE_DONE = 0  # reached k_end: nothing is pending
STATE_CHECK = 1  # some trial may fail at step k (non-finite, theta or rail limit): Python runs step k
BAD_FORCE = 2  # the law gave a non-finite force at step k; its output is in `unew`, the law's state is updated
TIME_STUCK = 3  # MuJoCo did not advance some trial's time in step k - 1 (`bad` says which)

# law kinds of :func:`law` (BatchController.fast)
LAW_NONE, LAW_SINE, LAW_SMC, LAW_IANSMC, LAW_NNSMC, LAW_LQR, LAW_STSMC = range(7)

# trials per group of a MuJoCo chunk (engine.run_trials): small enough that a group's
# models and datas stay in one core's cache between its steps (chosen, measured: docs/sweeps.md §9)
GROUP_SIZE = 16


@intrinsic
def _call2(typingctx, fn, a, b):
    """``fn(a, b)`` for a C function ``void fn(void*, void*)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [i64, i64]).as_pointer())
        builder.call(f, [args[1], args[2]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _call4(typingctx, fn, a, b, c, d):
    """``fn(a, b, c, (int) d)`` for a C function ``void fn(void*, void*, void*, int)``."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64, i32 = ir.IntType(64), ir.IntType(32)
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [i64, i64, i64, i32]).as_pointer())
        builder.call(f, [args[1], args[2], args[3], builder.trunc(args[4], i32)])
        return context.get_dummy_value()

    return sig, codegen


_LIB: ctypes.CDLL | None = None
_FNS: np.ndarray | None = None
_WARN: tuple[int, int] | None = None
_LOCK = threading.Lock()


def mujoco_library() -> ctypes.CDLL:
    """The ``mujoco`` package's own ``libmujoco`` (already loaded by it: the same copy, the same symbols).

    Raises
    ------
    RuntimeError
        When the library cannot be found next to the package (a build that links it
        statically); the message says so.
    """
    global _LIB
    with _LOCK:
        if _LIB is None:
            import mujoco

            here = Path(mujoco.__file__).parent
            found = sorted(here.glob("libmujoco*.so*")) + sorted(here.glob("libmujoco*.dylib")) + \
                sorted(here.glob("mujoco*.dll"))
            if not found:
                raise RuntimeError(f"the MuJoCo library was not found next to the mujoco package ({here}); "
                                   "the batched MuJoCo plant calls mj_step from compiled code and needs it")
            lib = ctypes.CDLL(str(found[0]))
            lib.mj_makeData.argtypes = [ctypes.c_void_p]
            lib.mj_makeData.restype = ctypes.c_void_p
            lib.mj_deleteData.argtypes = [ctypes.c_void_p]
            lib.mj_deleteData.restype = None
            lib.mj_forward.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
            lib.mj_forward.restype = None
            for name in ("mj_setState", "mj_getState"):
                getattr(lib, name).argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
                getattr(lib, name).restype = None
            _LIB = lib
        return _LIB


def mujoco_functions() -> np.ndarray:
    """Addresses of ``mj_step``, ``mj_setState``, ``mj_getState`` (for :func:`step_all`, :func:`run_steps`)."""
    global _FNS
    lib = mujoco_library()
    with _LOCK:
        if _FNS is None:
            def addr(name: str) -> int:
                return int(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value)

            _FNS = np.array([addr("mj_step"), addr("mj_setState"), addr("mj_getState")], dtype=np.int64)
        return _FNS


def warning_layout() -> tuple[int, int]:
    """(byte offset of ``warning[0].number`` in ``mjData``, byte stride between warnings).

    Taken from the bindings' own view of ``MjData.warning.number`` of a throw-away
    data, so it is this MuJoCo version's layout, not a hard-coded one.
    """
    global _WARN
    with _LOCK:
        if _WARN is None:
            import mujoco

            d = mujoco.MjData(mujoco.MjModel.from_xml_string("<mujoco/>"))
            w = d.warning.number
            _WARN = (int(w.ctypes.data) - int(d._address), int(w.strides[0]))
        return _WARN


def warning_counts(data_address: int, n_warning: int) -> np.ndarray:
    """``warning[i].number`` of the ``mjData`` at ``data_address`` (int32, one per warning kind)."""
    off, stride = warning_layout()
    words = stride // 4
    buf = (ctypes.c_int32 * (n_warning * words)).from_address(data_address + off)
    return np.ctypeslib.as_array(buf)[::words].copy()


@njit(**_JIT)
def step_all(fns, mp, dp, ids, every, n, cq, st, spec_in, spec_out):
    """One ``mj_step`` of each active simulation: forces in from ``cq``, state out to ``st`` (rows)."""
    for j in range(n):
        r = j if every else ids[j]
        _call4(fns[1], mp[r], dp[r], cq[r:].ctypes.data, spec_in)
        _call2(fns[0], mp[r], dp[r])
        _call4(fns[2], mp[r], dp[r], st[r:].ctypes.data, spec_out)


@njit(**_JIT)
def law(kind, P, sc, pc, V1, V2, M2, A, B, t, y, v, th, w, S, C, out):
    """The force of every active trial under the batched controller ``kind`` (its ``fast()`` arguments).

    The same kernels as the controllers' ``__call__`` (:mod:`nnsmc.sweep.batch_controllers`),
    with the same arguments, so the forces and the adaptive states are the same bits.
    """
    if kind == LAW_NONE:
        for i in range(out.shape[0]):
            out[i] = 0.0
    elif kind == LAW_SINE:
        f = P[0] * math.sin(P[1] * t)
        for i in range(out.shape[0]):
            out[i] = f
    elif kind == LAW_SMC:
        smc(sc, pc, y, v, th, w, S, C, P[0], P[1], P[2] != 0.0, P[3], out)
    elif kind == LAW_IANSMC:
        iansmc(sc, pc, y, v, th, w, S, C, P[0], P[1], P[2] != 0.0, P[3], P[4], P[5], P[6], P[7], P[8],
               A[0], A[1], A[2], out)
    elif kind == LAW_NNSMC:
        nnsmc(sc, pc, y, v, th, w, S, C, P[0], P[1], P[2] != 0.0, P[3], P[4], V1, M2, V2, P[5] != 0.0,
              A[0], B[0], B[1], B[2], A[3], B[3], out)
    elif kind == LAW_LQR:
        lqr(V1, P[0], P[1], y, v, th, w, P[2], out)
    else:  # LAW_STSMC
        stsmc(sc, pc, y, v, th, w, S, C, P[0], P[1], P[2], P[3], B[4], out)


@njit(**_JIT)
def run_steps(fns, mp, dp, ids, every, st, cq, qpos, qvel, time, ctrl, qfrc, spec_in, spec_out, last_time, bad,
              k0, k_end, control_every, dt, th_lim, rail, u, unew,
              kind, P, sc, pc, V1, V2, M2, A, B,
              rows0, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max, late_start, last_out,
              yv_prev, dist, Mm, ml, inertia, disturbed, use_fu1, use_d2, use_fu2):
    """Steps ``k0 .. k_end - 1`` of the engine's loop for one group; returns ``(k, how)``.

    Each step is the Python loop's, in its order: read the state, check it
    (:func:`state_ok`), sin/cos, the law every ``control_every`` steps, its
    finiteness, the metrics row (:func:`confirm`, row ``rows0 + k - k0``), the
    disturbances (:func:`mujoco_prepare`), :func:`step_all` and MuJoCo's time
    check.  ``how`` is one of :data:`RANGE_DONE`, :data:`STATE_CHECK`,
    :data:`BAD_FORCE`, :data:`TIME_STUCK`; steps ``k0 .. k - 1`` are complete.
    """
    n = u.shape[0]
    y, v, th, w = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    S, C = np.empty(n), np.empty(n)
    for k in range(k0, k_end):
        for j in range(n):
            r = j if every else ids[j]
            y[j], th[j] = qpos[r, 0], qpos[r, 1]
            v[j], w[j] = qvel[r, 0], qvel[r, 1]
        if not state_ok(y, v, th, w, th_lim, rail):
            return k, STATE_CHECK
        sincos(th, S, C)
        if k % control_every == 0:
            law(kind, P, sc, pc, V1, V2, M2, A, B, k * dt, y, v, th, w, S, C, unew)
            if not all_finite(unew):
                return k, BAD_FORCE
            for j in range(n):
                u[j] = unew[j]
        confirm(rows0 + k - k0, y, th, u, yd, band, prev, s1, s2, u_max, u_prev2, tv, theta_max, late_max,
                late_start, last_out)
        mujoco_prepare(ids, every, qpos, qvel, ctrl, qfrc, time, u, yv_prev, k == 0, dt, dist, Mm, ml, inertia,
                       disturbed, use_fu1, use_d2, use_fu2)
        step_all(fns, mp, dp, ids, every, n, cq, st, spec_in, spec_out)
        if not time_advanced(ids, every, time, last_time, bad):
            return k + 1, TIME_STUCK
    return k_end, RANGE_DONE
