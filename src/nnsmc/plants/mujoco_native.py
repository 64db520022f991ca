"""MuJoCo's own C functions called from compiled code: the library, its addresses, warning counters.

The batched MuJoCo plant (:mod:`nnsmc.sweep.mujoco_batch`) keeps one ``mjData``
per trial (made by ``mj_makeData``: no Python wrapper, which cost ~0.8 ms a
trial to build) and steps it by calling ``mj_step`` of the very ``libmujoco``
the ``mujoco`` package loaded, through its address.  Two pieces:

* :func:`~nnsmc.kernels.step_all` writes every active trial's force (and, disturbed, its time ``k dt``)
  with ``mj_setState``, calls ``mj_step`` and reads the new state back with
  ``mj_getState``; the data are never reset or restored between steps, so the
  trajectory is ``nnsmc run``'s, bit for bit (the tests compare them);
* :func:`~nnsmc.kernels.run_steps` runs whole steps of the engine's loop
  (:func:`nnsmc.sweep.engine._closed_loop`) for one group of trials: state
  checks, the control law (:func:`~nnsmc.kernels.law`), the streaming metrics, the
  disturbances and the step, until the loop needs Python (a trial may fail, a
  warning count is due, or the run ends) and returns where it stopped.

Why: a closed loop must step every trial at every step, and between two steps
of a group the Python loop cost 60-120 µs whatever the group's size, so the
groups had to be large (128 trials per thread), and 128 models and datas do
not stay in the core's cache from one step to the next: ``mj_step`` then cost
7-14 % more than in ``mujoco.rollout``, which steps one model many times.
Without Python between the steps a group can be small (:data:`nnsmc.sweep.engine.GROUP_SIZE`
trials), stays in cache, and the groups share the threads from one queue, so a
core slowed by other load no longer holds the others up (docs/sweeps.md §9).

The compiled pieces (:func:`~nnsmc.kernels.step_all`,
:func:`~nnsmc.kernels.law`, :func:`~nnsmc.kernels.run_steps`) are cached on
disk; numba decides whether a cached function is stale from its own file only,
so :mod:`nnsmc.kernels.cache` drops the whole core's cache when any of its files
changes (a law edited in another file would otherwise leave a stale loop).  Pointers are passed as 64-bit
integers and called through LLVM ``inttoptr``, so the compiled code holds no
address and can be cached on disk.

MuJoCo *errors* (not warnings) raised inside these calls go to MuJoCo's default
handler, which ends the process, where the bindings would raise: none can arise
for the twin the plant accepts (no contacts, a 13 MB arena of which a step uses
560 bytes, measured).
"""

from __future__ import annotations

import ctypes
import threading
from pathlib import Path

import numpy as np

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
    """Addresses of ``mj_step``, ``mj_setState``, ``mj_getState`` (for :func:`~nnsmc.kernels.step_all`, :func:`~nnsmc.kernels.run_steps`)."""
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
    buf = (ctypes.c_int32 * ((n_warning - 1) * words + 1)).from_address(data_address + off)
    return np.ctypeslib.as_array(buf)[::words].copy()
