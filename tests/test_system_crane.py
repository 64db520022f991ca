"""The overhead crane (nnsmc.systems.crane) against its own derivation and its MuJoCo twin."""

from __future__ import annotations

import math

import mujoco
import mpmath
import numpy as np
import pytest
import sympy as sp

from nnsmc.errors import InputError
from nnsmc.model import PlantConstants
from nnsmc.systems import crane

import system_checks as sc

DEFAULT = crane.Params()
OTHER = crane.Params(M=3.0, m=2.0, l=1.3, g=9.0)  # a load heavier relative to the trolley


# --- the derivation, by sympy --------------------------------------------------------------
def _derive(cart_pole: bool = False):
    """Positions, ``M(q)``, ``h(q, q')`` and the energy of the crane from its Lagrangian.

    ``cart_pole``: the cart-pole instead (bob at ``(y + l sin, +l cos)``), for the claim that
    the crane is the cart-pole with gravity reversed.
    """
    M, m, l, g = sp.symbols("M m l g", positive=True)
    y, th, v, w = sp.symbols("y theta v w", real=True)
    q, qd = (y, th), (v, w)
    trolley = sp.Matrix([y, 0, 0])
    load = sp.Matrix([y + l * sp.sin(th), 0, (1 if cart_pole else -1) * l * sp.cos(th)])

    def velocity(pos):
        return pos.jacobian(q) * sp.Matrix(qd)

    T = sp.Rational(1, 2) * M * velocity(trolley).dot(velocity(trolley)) \
        + sp.Rational(1, 2) * m * velocity(load).dot(velocity(load))
    V = m * g * load[2]
    L = T - V
    Mq = sp.hessian(T, qd)
    # Euler-Lagrange: d/dt dL/dq' - dL/dq = Q, with d/dt dL/dq' = M q'' + (d(dL/dq')/dq) q'
    h = sp.Matrix([sum(sp.diff(L, qd[i], q[j]) * qd[j] for j in range(2)) - sp.diff(L, q[i]) for i in range(2)])
    syms = (M, m, l, g, y, v, th, w)
    return syms, (trolley, load), Mq, h, T + V


SYMS, POSITIONS, M_SYM, H_SYM, E_SYM = _derive()


_EVAL = sp.lambdify(SYMS, (M_SYM, H_SYM, H_SYM.applyfunc(sc.parts), E_SYM), modules="mpmath")
_POS = sp.lambdify(SYMS, POSITIONS, modules="mpmath")


def reference(p: crane.Params, x) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray, np.ndarray]:
    """``(M, h, |h| parts, E, (f1, f2, b1, b2), scale of each)`` from the sympy derivation at 40 digits."""
    return sc.mp_reference(_EVAL, (p.M, p.m, p.l, p.g, x[0], x[1], x[2], x[3]))


def random_states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(-math.pi, math.pi, n),
                            rng.uniform(-8, 8, n)])


@pytest.mark.parametrize("p", [DEFAULT, OTHER], ids=["default", "other"])
def test_derivation_matches_mass_matrix_bias_energy_and_closed_form(p):
    # 20 random states; 1e-12 relative (to the size of the summed parts where a value is a
    # difference that can cancel).  Measured worst 1e-15.
    k = crane.constants(p)
    worst = 0.0
    for x in random_states(20, seed=1):
        Mref, href, hparts, Eref, tref, tscale = reference(p, x)
        got_M = crane.mass_matrix(p, x)
        got_h = crane.bias(p, x)
        got_t = np.array(crane.terms_closed(*k, *x))
        errs = (np.abs(got_M - Mref).max() / np.abs(Mref).max(),
                (np.abs(got_h - href) / np.maximum(hparts, 1e-300)).max(),
                abs(crane.energy(p, x) - Eref) / max(abs(Eref), 1e-300),
                (np.abs(got_t - tref) / tscale).max())
        worst = max(worst, *errs)
        assert max(errs) <= 1e-12, (x, errs)
    print(f"crane derivation: worst relative error {worst:.2e}")


def test_crane_is_the_cart_pole_with_gravity_reversed():
    # Symbolically: the cart-pole's M and h with g -> -g are the crane's.
    syms_cp, _, M_cp, h_cp, _ = _derive(cart_pole=True)
    g = syms_cp[3]
    assert sp.simplify(M_cp - M_SYM) == sp.zeros(2, 2)
    assert sp.simplify(h_cp.subs(g, -g) - H_SYM) == sp.zeros(2, 1)
    assert sp.simplify(h_cp - H_SYM) != sp.zeros(2, 1)  # and gravity does matter
    # Numerically, bit for bit: the constants are the cart-pole's products with g negated and
    # terms_closed is the compiled cart-pole formula, so the lead can reuse it unchanged.
    from nnsmc import kernels

    for p in (DEFAULT, OTHER, DEFAULT.scaled(0.8)):
        k = crane.constants(p)
        assert k == PlantConstants(p.M, p.m, p.l, 0.0, -p.g).row()
        for x in random_states(50, seed=2):
            f1, f2, b1, q = kernels.terms_sc(*k, math.sin(x[2]), math.cos(x[2]), x[3])
            assert crane.terms_closed(*k, *x) == (f1, f2, b1, -q)


def test_twin_body_positions_match_the_derivation():
    model = compile_twin(DEFAULT)
    data = mujoco.MjData(model)
    base = np.array(model.body("trolley").pos)  # the rail's height: a constant offset
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = (rng.uniform(-2, 2), 0.0, rng.uniform(-math.pi, math.pi), 0.0)
        data.qpos[list(crane.QPOS)] = [x[0], x[2]]
        mujoco.mj_kinematics(model, data)
        with mpmath.workdps(30):
            trolley, load = _POS(*[mpmath.mpf(v) for v in (DEFAULT.M, DEFAULT.m, DEFAULT.l, DEFAULT.g, *x)])
        trolley = np.array([float(v) for v in trolley]) + base
        load = np.array([float(v) for v in load]) + base
        np.testing.assert_allclose(data.xipos[model.body("trolley").id], trolley, rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.xipos[model.body("load").id], load, rtol=0, atol=1e-12)
    # at qpos = 0 the load hangs straight below the trolley
    data.qpos[:] = 0.0
    mujoco.mj_kinematics(model, data)
    assert data.xipos[model.body("load").id][2] == pytest.approx(base[2] - DEFAULT.l, abs=1e-15)


# --- the twin ---------------------------------------------------------------------------------
def compile_twin(p: crane.Params) -> mujoco.MjModel:
    return sc.compile_twin(crane, p)


def test_twin_is_undamped_frictionless_rk4_with_one_motor():
    model = compile_twin(DEFAULT)
    sc.assert_plain_twin(crane, model, "slider", "hinge")
    assert model.site("target") is not None and model.camera("track") is not None


@pytest.mark.parametrize("p", [DEFAULT, OTHER], ids=["default", "other"])
def test_twin_mass_matrix_and_accelerations_match_the_closed_form(p):
    # nnsmc crosscheck's own check (nnsmc.crosscheck.dynamics_check): 100 random states and forces,
    # mj_fullM element by element and qacc relative to its terms, <= 1e-9.  Measured ~1e-11 (the
    # load's 1e-12 kg m^2 inertia is the only modelled difference).
    sc.assert_twin_dynamics(p, "crane")


def test_twin_really_takes_the_parameters():
    # The MjSpec edit is compiled in (writing model.body_mass alone can be ignored): doubling the
    # masses doubles the twin's mass matrix.
    a, b = compile_twin(DEFAULT), compile_twin(DEFAULT.scaled(2.0))
    da, db = mujoco.MjData(a), mujoco.MjData(b)
    for d in (da, db):
        d.qpos[:] = [0.0, 0.4]
    Ma, Mb = np.zeros((2, 2)), np.zeros((2, 2))
    for model, data, out in ((a, da, Ma), (b, db, Mb)):
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, out)
    np.testing.assert_allclose(Mb, 2.0 * Ma, rtol=1e-10)  # the point inertia 1e-12 is not scaled
    longer = compile_twin(crane.Params(l=1.0))
    assert longer.body("load").ipos[2] == pytest.approx(-1.0) and longer.geom("load").pos[2] == pytest.approx(-1.0)


# --- an RK4 of terms_closed, written in tests/system_checks.py ---------------------------------
def rk4(p: crane.Params, x, u: float, dt: float):
    return np.array(sc.rk4_step(crane, crane.constants(p), tuple(float(v) for v in x), u, dt))


def test_open_loop_twin_follows_rk4_of_the_closed_form():
    # Tilted start, sine force (zero-order hold over each 1 ms step), 5 s: every coordinate
    # within 1e-6 (measured 3e-10, in theta_dot).
    p, dt, n = DEFAULT, 1e-3, 5000
    model = compile_twin(p)
    data = mujoco.MjData(model)
    idx = list(crane.QPOS)
    x = np.array([0.0, 0.0, 0.3, 0.0])
    data.qpos[idx], data.qvel[idx] = [x[0], x[2]], [x[1], x[3]]
    worst = np.zeros(4)
    for i in range(n):
        u = 2.0 * math.sin(2.0 * math.pi * 0.5 * i * dt)
        data.ctrl[0] = u
        mujoco.mj_step(model, data)
        x = rk4(p, x, u, dt)
        twin = np.array([data.qpos[idx[0]], data.qvel[idx[0]], data.qpos[idx[1]], data.qvel[idx[1]]])
        worst = np.maximum(worst, np.abs(twin - x))
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    assert abs(x[0]) > 0.05 and abs(x[2]) > 0.05  # the force and the sway really moved it
    print("crane open loop: max |twin - rk4| per coordinate", " ".join(f"{v:.2e}" for v in worst))
    assert worst.max() <= 1e-6, worst


def test_rk4_conserves_energy_of_passive_undamped_crane():
    # u = 0 from a 1 rad sway, 10 s at 1 ms.  Measured relative drift 1e-11; bound 1e-9 (an
    # energy() inconsistent with terms_closed, e.g. the wrong sign of g, drifts by O(1)).
    p, dt, n = DEFAULT, 1e-3, 10_000
    x = np.array([0.0, 0.0, 1.0, 0.0])
    e0 = crane.energy(p, x)
    drift, through_bottom = 0.0, False
    for _ in range(n):
        x = rk4(p, x, 0.0, dt)
        drift = max(drift, abs(crane.energy(p, x) - e0) / abs(e0))
        through_bottom |= abs(x[2]) < 1e-2
    assert through_bottom, "the load never swung through the bottom: the test would be trivial"
    print(f"crane energy: relative drift over 10 s {drift:.2e}")
    assert drift < 1e-9, drift


# --- parameters ------------------------------------------------------------------------------------
def test_params_match_their_declarations():
    sc.assert_params_declared(crane, DEFAULT)
    assert crane.U_MAX > 0 and crane.NAME == "crane" and len(crane.COORDINATES) == 4


@pytest.mark.parametrize("name", ["M", "m", "l", "g"])
@pytest.mark.parametrize("value", [-1.0, 0.0, math.nan, math.inf, "1"], ids=["negative", "zero", "nan", "inf", "str"])
def test_bad_mass_or_length_is_refused(name, value):
    with pytest.raises(InputError, match=f"^{name} = "):
        crane.Params(**{name: value})


@pytest.mark.parametrize("values", [dict(m=1e-200, l=1e-200), dict(M=1e300, m=1e300, l=1e10), dict(M=1e-30, m=1.0)],
                         ids=["underflow", "overflow", "singular"])
def test_values_the_closed_form_cannot_step_are_refused(values):
    with pytest.raises(InputError, match="floating point"):
        crane.Params(**values)


def test_scaled_multiplies_the_masses_only():
    assert set(crane.MASS_NAMES) == {"M", "m"}
    sc.assert_scaled_masses_only(crane, OTHER, 1.25)
