"""MuJoCo's own C functions called from compiled code (:mod:`nnsmc.plants.mujoco_native` says why).

:func:`native_call2` and :func:`native_call4` call a C function at an address;
:func:`step_all` is one ``mj_step`` of each active simulation of a group, its force in and its
state out through ``mj_setState`` / ``mj_getState``; :func:`mujoco_prepare` writes the forces
(and the times the disturbance callback reads), :func:`time_advanced` checks that MuJoCo's time
moved on.
"""

from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .numeric import JIT


@intrinsic
def native_call2(typingctx, fn, a, b):
    """``fn(a, b)`` for a C function ``void fn(void*, void*)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [i64, i64]).as_pointer())
        builder.call(f, [args[1], args[2]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def native_call4(typingctx, fn, a, b, c, d):
    """``fn(a, b, c, (int) d)`` for a C function ``void fn(void*, void*, void*, int)``."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64, i32 = ir.IntType(64), ir.IntType(32)
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [i64, i64, i64, i32]).as_pointer())
        builder.call(f, [args[1], args[2], args[3], builder.trunc(args[4], i32)])
        return context.get_dummy_value()

    return sig, codegen


@njit(**JIT)
def step_all(fns, mp, dp, ids, every, n, cq, st, spec_in, spec_out):
    """One ``mj_step`` of each active simulation: forces in from ``cq``, state out to ``st`` (rows)."""
    for j in range(n):
        r = j if every else ids[j]
        native_call4(fns[1], mp[r], dp[r], cq[r:].ctypes.data, spec_in)
        native_call2(fns[0], mp[r], dp[r])
        native_call4(fns[2], mp[r], dp[r], st[r:].ctypes.data, spec_out)


# --- the MuJoCo batch's inputs -------------------------------------------------------------
@njit(**JIT)
def mujoco_prepare(ids, every, ctrl, when, u, t, timed):
    """Write the force of every active simulation (rows ``ids[j]``, or ``j`` if ``every``) and,
    if ``timed``, its time ``t = k dt``: the disturbance callback then evaluates the scenario
    at the analytic plant's stage times (:mod:`nnsmc.plants.mujoco_disturbance`)."""
    for j in range(u.shape[0]):
        r = j if every else ids[j]
        ctrl[r, 0] = u[j]
        if timed:
            when[r, 0] = t


@njit(**JIT)
def time_advanced(ids, every, time, last_time, bad):
    """MuJoCo advanced every active simulation's time (a reset sends it back to 0).

    ``bad[j]`` is set for simulation ``ids[j]`` (row ``j`` if ``every``) whose time did
    not grow; ``last_time`` takes the new times.  Returns True when none is bad.
    """
    ok = True
    for j in range(bad.shape[0]):
        r = j if every else ids[j]
        t = time[r]
        b = not (t > last_time[r])
        bad[j] = b
        if b:
            ok = False
        last_time[r] = t
    return ok
