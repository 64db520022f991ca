"""Checks of tests/test_system_twolink.py (the pendubot and the acrobot alike).

The two systems are one mechanism with a different actuated joint, so the independent
references live here once:

* :func:`lagrangian`: sympy builds the positions of the bodies from the physical parameters
  (not from theta1..theta5), the Lagrangian, and M(q), h(q, q') by Euler-Lagrange;
* :func:`rk4_run`: classical RK4 of a system's ``terms_closed`` on Python floats
  (:func:`system_checks.rk4_step`, shared with the crane and the Furuta pendulum);
* :func:`twin`: the system's MJCF compiled with given parameters (:func:`system_checks.compile_twin`).

``perm`` is a system's (actuated, passive) joint indices in joint order (0 = shoulder,
1 = elbow), typed into each test file from the brief, not read from the module under test.
"""

from __future__ import annotations

import functools
import math
from types import ModuleType
from typing import Callable

import mujoco
import numpy as np
import sympy as sp
from system_checks import MODELS, compile_twin, derivative, parts, rk4_step, twin_dynamics_errors  # noqa: F401 (the tests' names)

PARAM_ORDER = ("m1", "m2", "L1", "L2", "l1", "l2", "J1", "J2", "g")


@functools.lru_cache(maxsize=1)
def lagrangian() -> dict[str, Callable]:
    """Lambdified ``M(q)``, ``h(q, q')``, their term-wise magnitudes (system_checks.parts) and the body positions.

    Every function takes ``(q1, q2, q1d, q2d, m1, m2, L1, L2, l1, l2, J1, J2, g)``.
    """
    t = sp.Symbol("t")
    m1, m2, L1, L2, l1, l2, J1, J2, g = sp.symbols(" ".join(PARAM_ORDER), positive=True)
    q1f, q2f = sp.Function("q1")(t), sp.Function("q2")(t)
    # Positions in the x-z plane: the cart-pole's hinge convention, q1 from the upright, q2 relative.
    com1 = sp.Matrix([l1 * sp.sin(q1f), l1 * sp.cos(q1f)])
    elbow = sp.Matrix([L1 * sp.sin(q1f), L1 * sp.cos(q1f)])
    com2 = elbow + sp.Matrix([l2 * sp.sin(q1f + q2f), l2 * sp.cos(q1f + q2f)])
    v1, v2 = com1.diff(t), com2.diff(t)
    w1, w2 = q1f.diff(t), (q1f + q2f).diff(t)
    T = (m1 * v1.dot(v1) + m2 * v2.dot(v2) + J1 * w1**2 + J2 * w2**2) / 2
    V = g * (m1 * com1[1] + m2 * com2[1])
    L = T - V
    q = [q1f, q2f]
    qd = [c.diff(t) for c in q]
    qdd = [c.diff(t, 2) for c in q]
    eqs = [sp.diff(sp.diff(L, qd[i]), t) - sp.diff(L, q[i]) for i in range(2)]  # = tau_i
    M = sp.Matrix(2, 2, lambda i, j: sp.expand(eqs[i]).coeff(qdd[j]))
    h = sp.Matrix([sp.expand(eqs[i].subs({qdd[0]: 0, qdd[1]: 0})) for i in range(2)])
    # plain symbols for lambdify
    a1, a2, b1, b2 = sp.symbols("a1 a2 b1 b2")
    plain = {qd[0]: b1, qd[1]: b2}
    plain_q = {q1f: a1, q2f: a2}

    def flat(expr: sp.Expr) -> sp.Expr:
        return expr.subs(plain).subs(plain_q)


    args = (a1, a2, b1, b2, m1, m2, L1, L2, l1, l2, J1, J2, g)
    M_flat, h_flat = M.applyfunc(flat), h.applyfunc(flat)
    energy = (T + V).subs(plain).subs(plain_q)
    make = functools.partial(sp.lambdify, args, modules="numpy")
    return {
        "M": make(M_flat),
        "h": make(h_flat),
        "M_scale": make(M_flat.applyfunc(parts)),
        "h_scale": make(h_flat.applyfunc(parts)),
        "energy": make(energy),
        "energy_scale": make(parts(energy)),
        "com1": make(com1.subs(plain_q)),
        "elbow": make(elbow.subs(plain_q)),
        "com2": make(com2.subs(plain_q)),
    }


def param_values(p: object) -> tuple[float, ...]:
    return tuple(float(getattr(p, name)) for name in PARAM_ORDER)


def joint_state(x: np.ndarray, perm: tuple[int, int]) -> tuple[float, float, float, float]:
    """``(q1, q2, q1d, q2d)`` from a system state ``(x_act, x_act', x_pas, x_pas')``."""
    q, qd = [0.0, 0.0], [0.0, 0.0]
    q[perm[0]], qd[perm[0]], q[perm[1]], qd[perm[1]] = x
    return q[0], q[1], qd[0], qd[1]


def reference(p: object, x: np.ndarray, perm: tuple[int, int]) -> dict[str, np.ndarray]:
    """The sympy model at ``x`` in the system's (actuated, passive) order, with rounding scales."""
    ref = lagrangian()
    args = joint_state(x, perm) + param_values(p)
    ix = np.ix_(perm, perm)
    M = np.array(ref["M"](*args), dtype=float)[ix]
    h = np.array(ref["h"](*args), dtype=float).ravel()[list(perm)]
    Minv = np.linalg.inv(M)
    h_scale = np.array(ref["h_scale"](*args), dtype=float).ravel()[list(perm)]
    return {
        "M": M,
        "h": h,
        "M_scale": np.array(ref["M_scale"](*args), dtype=float)[ix],
        "h_scale": h_scale,
        "f": -Minv @ h,
        "b": Minv[:, 0],
        # f = -M^-1 h: its rounding is relative to |M^-1| |h|_terms, not to f (which crosses zero)
        "f_scale": np.abs(Minv) @ h_scale,
        "b_scale": np.abs(Minv).max(axis=1),
        "energy": float(ref["energy"](*args)),
        "energy_scale": float(ref["energy_scale"](*args)),
    }


def random_states(n: int, seed: int, rate: float = 8.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-rate, rate, n),
                            rng.uniform(-math.pi, math.pi, n), rng.uniform(-rate, rate, n)])


def twin(system: ModuleType, p: object, dt: float = 0.001) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = compile_twin(system, p, dt)
    return model, mujoco.MjData(model)


def set_state(system: ModuleType, data: mujoco.MjData, x: np.ndarray) -> None:
    a, b = system.QPOS
    data.qpos[a], data.qvel[a], data.qpos[b], data.qvel[b] = x


def get_state(system: ModuleType, data: mujoco.MjData) -> np.ndarray:
    a, b = system.QPOS
    return np.array([data.qpos[a], data.qvel[a], data.qpos[b], data.qvel[b]])


def rk4_run(system: ModuleType, p: object, x0: np.ndarray, u_of_t: Callable[[float], float], dt: float,
            steps: int) -> np.ndarray:
    """Classical RK4 of ``terms_closed``, ``u`` held over each step; rows are the states at k dt."""
    k = system.constants(p)
    x = tuple(float(v) for v in x0)
    out = np.empty((steps + 1, 4))
    out[0] = x
    for n in range(steps):
        x = rk4_step(system, k, x, u_of_t(n * dt), dt)
        out[n + 1] = x
    return out


def twin_run(system: ModuleType, p: object, x0: np.ndarray, u_of_t: Callable[[float], float], dt: float,
             steps: int) -> np.ndarray:
    """The MJCF twin under MuJoCo's RK4, ``ctrl`` held over each step; rows as :func:`rk4_run`."""
    model, data = twin(system, p, dt)
    set_state(system, data, x0)
    out = np.empty((steps + 1, 4))
    out[0] = get_state(system, data)
    for n in range(steps):
        data.ctrl[0] = u_of_t(n * dt)
        mujoco.mj_step(model, data)
        out[n + 1] = get_state(system, data)
    # a bad state makes MuJoCo warn and silently reset: none may have happened
    assert all(int(w.number) == 0 for w in data.warning), [int(w.number) for w in data.warning]
    return out


# --- the five checks of the brief, each returning what it measured ------------------------------
def derivation_errors(system: ModuleType, p: object, perm: tuple[int, int], n: int = 20, seed: int = 1) -> dict[str, float]:
    """Worst relative error of mass_matrix, bias, energy and terms_closed against the sympy model."""
    k = system.constants(p)
    worst = {"M": 0.0, "h": 0.0, "energy": 0.0, "f": 0.0, "b": 0.0}
    for x in random_states(n, seed):
        ref = reference(p, x, perm)
        f1, f2, b1, b2 = system.terms_closed(*k, *x)
        errors = {
            "M": np.abs(system.mass_matrix(p, x) - ref["M"]) / ref["M_scale"],
            "h": np.abs(system.bias(p, x) - ref["h"]) / ref["h_scale"],
            "energy": abs(system.energy(p, x) - ref["energy"]) / ref["energy_scale"],
            "f": np.abs(np.array([f1, f2]) - ref["f"]) / ref["f_scale"],
            "b": np.abs(np.array([b1, b2]) - ref["b"]) / ref["b_scale"],
        }
        for key, err in errors.items():
            worst[key] = max(worst[key], float(np.max(err)))
    return worst


def position_errors(system: ModuleType, p: object, n: int = 20, seed: int = 2) -> float:
    """Worst distance [m] between the twin's body positions and the sympy Lagrangian's."""
    ref = lagrangian()
    model, data = twin(system, p)
    ids = {name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in ("link1", "link2")}
    shoulder = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "shoulder")
    elbow = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "elbow")
    rng = np.random.default_rng(seed)
    worst = 0.0
    for q1, q2 in rng.uniform(-math.pi, math.pi, (n, 2)):
        data.qpos[model.jnt_qposadr[shoulder]] = q1
        data.qpos[model.jnt_qposadr[elbow]] = q2
        mujoco.mj_kinematics(model, data)
        args = (q1, q2, 0.0, 0.0) + param_values(p)
        xz = lambda v: np.array([v[0], v[2]])  # noqa: E731 (the plane of motion)
        pairs = ((xz(data.xipos[ids["link1"]]), ref["com1"](*args)),
                 (xz(data.xpos[ids["link2"]]), ref["elbow"](*args)),
                 (xz(data.xipos[ids["link2"]]), ref["com2"](*args)))
        for got, want in pairs:
            worst = max(worst, float(np.max(np.abs(got - np.asarray(want, dtype=float).ravel()))))
        # the motion stays in the x-z plane
        worst = max(worst, float(np.max(np.abs(data.xipos[1:, 1]))))
    return worst


def energy_drift(system: ModuleType, p: object, x0: np.ndarray, seconds: float = 10.0, dt: float = 0.001,
                 twin_too: bool = True) -> dict[str, float]:
    """Largest |E(t) - E(0)| over the run, relative to theta4 + theta5 (the potential's amplitude)."""
    steps = int(round(seconds / dt))
    k = system.constants(p)
    scale = k[3] + k[4]
    out = {}
    runs = {"rk4": rk4_run(system, p, x0, lambda t: 0.0, dt, steps)}
    if twin_too:
        runs["twin"] = twin_run(system, p, x0, lambda t: 0.0, dt, steps)
    for name, xs in runs.items():
        energy = np.array([system.energy(p, x) for x in xs])
        out[name] = float(np.max(np.abs(energy - energy[0]))) / scale
    out["max_rate"] = float(np.max(np.abs(runs["rk4"][:, [1, 3]])))
    return out


def first_entry(system: ModuleType, p: object, x0: tuple[float, ...], law: Callable[[tuple[float, ...]], float],
                seconds: float, angle: float = 0.3, rate: float = 3.0, dt: float = 0.001) -> dict[str, float | None]:
    """RK4 of terms_closed under ``u = law(x)`` held over each step, until the state first enters
    ``|q1|, |q2| < angle`` (wrapped) with ``|q1'|, |q2'| < rate``; what the run needed."""
    k = system.constants(p)
    x = tuple(float(v) for v in x0)
    peak = 0.0
    for n in range(int(round(seconds / dt))):
        u = law(x)
        peak = max(peak, abs(u))
        x = rk4_step(system, k, x, u, dt)
        if (max(abs(math.remainder(x[0], 2 * math.pi)), abs(math.remainder(x[2], 2 * math.pi))) < angle
                and max(abs(x[1]), abs(x[3])) < rate):
            return {"time": (n + 1) * dt, "peak_torque": peak, "rate": max(abs(x[1]), abs(x[3])),
                    "energy_excess": system.energy(p, x) - (k[3] + k[4])}
    return {"time": None, "peak_torque": peak}
