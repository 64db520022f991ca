"""The rotary (Furuta) pendulum (nnsmc.systems.furuta) against its own derivation and its MuJoCo twin."""

from __future__ import annotations

import math

import mpmath
import mujoco
import numpy as np
import pytest
import sympy as sp

from nnsmc.errors import InputError
from nnsmc.systems import furuta

import system_checks as sc

DEFAULT = furuta.Params()  # the QUBE-Servo 2
OTHER = furuta.Params(m_r=0.3, L_r=0.2, m_p=0.1, L_p=0.4, g=9.0)  # a larger, heavier unit


# --- the derivation, by sympy, from the bodies' positions and orientations --------------------
def _rot(axis: str, a: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(a), sp.sin(a)
    if axis == "z":
        return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])  # about x


def _derive():
    """Kinematics, ``M(q)``, ``h(q, q')`` and the energy of the rotary pendulum from its Lagrangian.

    The arm turns about the world's z by ``phi``, the pendulum about the arm's x by ``theta``:
    ``R_arm = Rz(phi)``, ``R_pend = Rz(phi) Rx(theta)``; the arm's centre at ``R_arm (L_r/2, 0, 0)``,
    the hinge at ``R_arm (L_r, 0, 0)``, the pendulum's centre at the hinge plus
    ``R_pend (0, 0, L_p/2)``.  Each rod's rotational energy is ``½ ω_bᵀ I_b ω_b`` with ``ω_b``
    from ``R^T R'`` and its inertia in its own frame (zero about its long axis).
    """
    m_r, L_r, m_p, L_p, g = sp.symbols("m_r L_r m_p L_p g", positive=True)
    phi, th, v, w = sp.symbols("phi theta v w", real=True)
    q, qd = (phi, th), (v, w)
    R_arm = _rot("z", phi)
    R_pend = R_arm * _rot("x", th)
    arm_c = R_arm * sp.Matrix([L_r / 2, 0, 0])
    hinge = R_arm * sp.Matrix([L_r, 0, 0])
    pend_c = hinge + R_pend * sp.Matrix([0, 0, L_p / 2])

    def rate(expr):
        return sum((sp.diff(expr, q[j]) * qd[j] for j in range(2)), sp.zeros(*expr.shape))

    def omega_body(R):
        W = R.T * rate(R)  # skew-symmetric
        return sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])

    J_r, J_p = m_r * L_r**2 / 12, m_p * L_p**2 / 12
    I_arm = sp.diag(0, J_r, J_r)  # rod along the arm's x
    I_pend = sp.diag(J_p, J_p, 0)  # rod along the pendulum's z
    wa, wp = omega_body(R_arm), omega_body(R_pend)
    va, vp = rate(arm_c), rate(pend_c)
    T = (sp.Rational(1, 2) * m_r * va.dot(va) + sp.Rational(1, 2) * (wa.T * I_arm * wa)[0]
         + sp.Rational(1, 2) * m_p * vp.dot(vp) + sp.Rational(1, 2) * (wp.T * I_pend * wp)[0])
    V = m_r * g * arm_c[2] + m_p * g * pend_c[2]
    L = T - V
    Mq = sp.hessian(T, qd)
    h = sp.Matrix([sum(sp.diff(L, qd[i], q[j]) * qd[j] for j in range(2)) - sp.diff(L, q[i]) for i in range(2)])
    syms = (m_r, L_r, m_p, L_p, g, phi, v, th, w)
    return syms, (arm_c, hinge, pend_c, R_pend), Mq, h, T + V


SYMS, KINEMATICS, M_SYM, H_SYM, E_SYM = _derive()


_EVAL = sp.lambdify(SYMS, (M_SYM, H_SYM, H_SYM.applyfunc(sc.parts), E_SYM), modules="mpmath")
_KIN = sp.lambdify(SYMS, KINEMATICS, modules="mpmath")


def _args(p: furuta.Params, x) -> list:
    return [mpmath.mpf(float(v)) for v in (p.m_r, p.L_r, p.m_p, p.L_p, p.g, x[0], x[1], x[2], x[3])]


def reference(p: furuta.Params, x):
    """``(M, h, |h| parts, E, (f1, f2, b1, b2), scale of each)`` from the sympy derivation at 40 digits."""
    return sc.mp_reference(_EVAL, (p.m_r, p.L_r, p.m_p, p.L_p, p.g, x[0], x[1], x[2], x[3]))


def random_states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-20, 20, n),
                            rng.uniform(-math.pi, math.pi, n), rng.uniform(-20, 20, n)])


@pytest.mark.parametrize("p", [DEFAULT, OTHER], ids=["qube", "other"])
def test_derivation_matches_mass_matrix_bias_energy_and_closed_form(p):
    # 20 random states; 1e-12 relative (to the size of the summed parts where a value is a
    # difference that can cancel).  Measured worst 1e-15.
    k = furuta.constants(p)
    assert k[4] == 0.0
    worst = 0.0
    for x in random_states(20, seed=1):
        Mref, href, hparts, Eref, tref, tscale = reference(p, x)
        errs = (np.abs(furuta.mass_matrix(p, x) - Mref).max() / np.abs(Mref).max(),
                (np.abs(furuta.bias(p, x) - href) / np.maximum(hparts, 1e-300)).max(),
                abs(furuta.energy(p, x) - Eref) / max(abs(Eref), 1e-300),
                (np.abs(np.array(furuta.terms_closed(*k, *x)) - tref) / tscale).max())
        worst = max(worst, *errs)
        assert max(errs) <= 1e-12, (x, errs)
    print(f"furuta derivation: worst relative error {worst:.2e}")


# --- the twin ---------------------------------------------------------------------------------
def compile_twin(p: furuta.Params) -> mujoco.MjModel:
    return sc.compile_twin(furuta, p)


@pytest.mark.parametrize("p", [DEFAULT, OTHER], ids=["qube", "other"])
def test_twin_body_positions_and_orientation_match_the_derivation(p):
    # The sign conventions of the sympy Lagrangian are the twin's: at random joint angles the
    # centres of mass (xipos), the pendulum's hinge (xpos) and its orientation (xmat) agree.
    model = compile_twin(p)
    data = mujoco.MjData(model)
    idx = list(furuta.QPOS)
    base = np.array(model.body("arm").pos)  # the arm's hinge on top of the housing
    arm, pend = model.body("arm").id, model.body("pendulum").id
    for x in random_states(20, seed=2):
        data.qpos[idx] = [x[0], x[2]]
        mujoco.mj_kinematics(model, data)
        with mpmath.workdps(30):
            arm_c, hinge, pend_c, R = (np.array(mpmath.matrix(a).tolist(), dtype=float) for a in _KIN(*_args(p, x)))
        np.testing.assert_allclose(data.xipos[arm], arm_c.ravel() + base, rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.xpos[pend], hinge.ravel() + base, rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.xipos[pend], pend_c.ravel() + base, rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.xmat[pend].reshape(3, 3), R, rtol=0, atol=1e-12)
    # qpos = 0: arm along +x, pendulum upright; a positive theta leans it towards -y
    data.qpos[idx] = [0.0, 0.3]
    mujoco.mj_kinematics(model, data)
    lean = data.xipos[pend] - data.xpos[pend]
    assert lean[1] < 0 and lean[2] > 0 and abs(lean[0]) < 1e-15
    assert data.xpos[pend][0] == pytest.approx(p.L_r, abs=1e-15)


def test_twin_is_undamped_frictionless_rk4_with_one_motor():
    model = compile_twin(DEFAULT)
    sc.assert_plain_twin(furuta, model, "arm", "pendulum")
    np.testing.assert_array_equal(model.jnt_axis[model.joint("arm").id], [0, 0, 1])
    assert model.camera("side") is not None


@pytest.mark.parametrize("p", [DEFAULT, OTHER], ids=["qube", "other"])
def test_twin_mass_matrix_and_accelerations_match_the_closed_form(p):
    # nnsmc crosscheck's own check (nnsmc.crosscheck.dynamics_check): 100 random states and torques,
    # mj_fullM element by element and qacc relative to its terms, <= 1e-9.  Measured: mass matrix
    # 5e-12, accelerations 7e-12; the rods' 2e-15 kg m^2 inertia about their own axes
    # (ROD_AXIS_INERTIA) is the only modelled difference (with 1e-14 the accelerations differed by 1.1e-9).
    sc.assert_twin_dynamics(p, "furuta")


def test_twin_really_takes_the_parameters():
    # Doubling the masses doubles the twin's mass matrix (up to the unscaled 2e-15 axis inertia),
    # and the lengths move the hinge and the geoms.
    a, b = compile_twin(DEFAULT), compile_twin(DEFAULT.scaled(2.0))
    out = []
    for model in (a, b):
        data = mujoco.MjData(model)
        data.qpos[:] = [0.3, 0.7]
        mujoco.mj_forward(model, data)
        M = np.zeros((2, 2))
        mujoco.mj_fullM(model, data, M)
        out.append(M)
    np.testing.assert_allclose(out[1], 2.0 * out[0], rtol=1e-9)
    longer = compile_twin(furuta.Params(L_r=0.2, L_p=0.3))
    assert longer.body("pendulum").pos[0] == pytest.approx(0.2) and longer.geom("tip").pos[2] == pytest.approx(0.3)


# --- an RK4 of terms_closed, written in tests/system_checks.py ---------------------------------
def rk4(p: furuta.Params, x, u: float, dt: float):
    return np.array(sc.rk4_step(furuta, furuta.constants(p), tuple(float(v) for v in x), u, dt))


def open_loop(p: furuta.Params, x0, amplitude: float, n: int = 5000, dt: float = 1e-3):
    """Max |twin - RK4| per coordinate over ``n`` steps of a 1 Hz sine torque, and the final state."""
    model = compile_twin(p)
    data = mujoco.MjData(model)
    idx = list(furuta.QPOS)
    x = np.array(x0, dtype=float)
    data.qpos[idx], data.qvel[idx] = [x[0], x[2]], [x[1], x[3]]
    worst = np.zeros(4)
    for i in range(n):
        u = amplitude * math.sin(2.0 * math.pi * i * dt)
        data.ctrl[0] = u
        mujoco.mj_step(model, data)
        x = rk4(p, x, u, dt)
        twin = np.array([data.qpos[idx[0]], data.qvel[idx[0]], data.qpos[idx[1]], data.qvel[idx[1]]])
        worst = np.maximum(worst, np.abs(twin - x))
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    return worst, x


def test_open_loop_twin_follows_rk4_of_the_closed_form():
    # Tilted 0.6 rad from hanging, a 1 Hz sine torque of 0.4 U_MAX (zero-order hold over each
    # 1 ms step), 5 s: every coordinate within 1e-6 (measured 2e-10, in theta_dot).
    worst, x = open_loop(DEFAULT, (0.0, 0.0, math.pi - 0.6, 0.0), 0.4 * furuta.U_MAX)
    assert abs(x[0]) > 0.05  # the torque really turned the arm
    print("furuta open loop (swinging about hanging): max |twin - rk4|", " ".join(f"{v:.2e}" for v in worst))
    assert worst.max() <= 1e-6, worst


def test_open_loop_from_near_upright_stays_within_tolerance():
    # Falling from 0.3 rad off the upright the pendulum swings back up near it every period, where
    # differences grow about as exp(13 t) (the upright's unstable eigenvalue): a harder case.  Measured 6.3e-9 (theta_dot).
    worst, _ = open_loop(DEFAULT, (0.0, 0.0, 0.3, 0.0), 0.4 * furuta.U_MAX)
    print("furuta open loop (falling from upright): max |twin - rk4|", " ".join(f"{v:.2e}" for v in worst))
    assert worst.max() <= 1e-6, worst


def test_rk4_conserves_energy_of_passive_undamped_pendulum():
    # u = 0, falling from 0.3 rad off the upright with the arm turning freely, 10 s at 1 ms.
    # Measured relative drift 1.3e-8 at 1 ms and 6.7e-10 at 0.5 ms: a factor 19, RK4's dt^4
    # (the QUBE's pendulum is fast, sqrt(G / J2) = 10.7 rad/s).  Bound 5e-8 at 1 ms, and the
    # drift must shrink at least 8-fold when dt halves: an energy() inconsistent with
    # terms_closed (e.g. the coupling's sign flipped) drifts by O(1) whatever the step.
    p = DEFAULT

    def drift_of(dt: float, n: int) -> float:
        x = np.array([0.0, 0.0, 0.3, 0.0])
        e0 = furuta.energy(p, x)
        drift, through_bottom, arm_moved = 0.0, False, False
        for _ in range(n):
            x = rk4(p, x, 0.0, dt)
            drift = max(drift, abs(furuta.energy(p, x) - e0) / abs(e0))
            through_bottom |= abs(math.cos(x[2]) + 1.0) < 1e-2
            arm_moved |= abs(x[0]) > 0.1
        assert through_bottom and arm_moved, "the pendulum never swung through the bottom or the arm never moved"
        return drift

    coarse, fine = drift_of(1e-3, 10_000), drift_of(5e-4, 20_000)
    print(f"furuta energy: relative drift over 10 s {coarse:.2e} at 1 ms, {fine:.2e} at 0.5 ms")
    assert coarse < 5e-8, coarse
    assert fine < coarse / 8, (coarse, fine)


# --- parameters ------------------------------------------------------------------------------------
def test_params_match_their_declarations_and_the_data_sheet():
    sc.assert_params_declared(furuta, DEFAULT)
    assert (DEFAULT.m_r, DEFAULT.L_r, DEFAULT.m_p, DEFAULT.L_p) == (0.095, 0.085, 0.024, 0.129)
    # stall torque at the amplifier's 10 V: k_m V / R_m = 0.042 * 10 / 8.4
    assert furuta.U_MAX == pytest.approx(0.05, rel=1e-12)


@pytest.mark.parametrize("name", ["m_r", "L_r", "m_p", "L_p", "g"])
@pytest.mark.parametrize("value", [-1.0, 0.0, math.nan, math.inf, None], ids=["negative", "zero", "nan", "inf", "none"])
def test_bad_mass_or_length_is_refused(name, value):
    with pytest.raises(InputError, match=f"^{name} = "):
        furuta.Params(**{name: value})


@pytest.mark.parametrize("values", [dict(m_p=1e-200, L_p=1e-100), dict(m_r=1e300, L_r=1e300)],
                         ids=["underflow", "overflow"])
def test_values_the_closed_form_cannot_step_are_refused(values):
    with pytest.raises(InputError, match="floating point"):
        furuta.Params(**values)


def test_scaled_multiplies_the_masses_only():
    assert set(furuta.MASS_NAMES) == {"m_r", "m_p"}
    sc.assert_scaled_masses_only(furuta, OTHER, 0.8)
    s = OTHER.scaled(0.8)
    np.testing.assert_allclose(furuta.mass_matrix(s, (0, 0, 0.4, 0)), 0.8 * furuta.mass_matrix(OTHER, (0, 0, 0.4, 0)),
                               rtol=1e-15)


# --- the optional energy swing-up ----------------------------------------------------------------
@pytest.mark.parametrize("p, theta0, within", [(DEFAULT, math.pi, 4.0), (DEFAULT, math.pi - 0.1, 4.0),
                                               (DEFAULT, -math.pi + 0.05, 4.0), (DEFAULT.scaled(0.8), math.pi, 6.0),
                                               (DEFAULT.scaled(1.2), math.pi, 6.0)],
                         ids=["hanging", "hanging-0.1", "hanging+0.05", "mass x0.8", "mass x1.2"])
def test_swingup_brings_the_pendulum_near_the_upright(p, theta0, within):
    # From (near) hanging at rest, on an RK4 of terms_closed at 1 ms under |tau| <= U_MAX: |theta|
    # (mod 2 pi) < 0.3 rad within the stated time, with the pendulum's energy within 5 % of its
    # upright value there and the arm within 1.5 rad of 0.  Measured on the QUBE from pi: 3.26 s,
    # energy -2.0 %, arm 0.92 rad; mass x0.8: 4.73 s, -3.1 %; x1.2: 2.58 s, -3.2 % (1.14 rad).
    dt = 1e-3
    x = np.array([0.0, 0.0, theta0, 0.0])
    G = furuta.constants(p)[3]
    arm = 0.0
    for i in range(int(round(within / dt))):
        u = furuta.swingup_torque(p, x)
        assert abs(u) <= furuta.U_MAX
        x = rk4(p, x, u, dt)
        arm = max(arm, abs(x[0]))
        if abs(math.remainder(x[2], 2.0 * math.pi)) < 0.3:
            break
    else:
        pytest.fail(f"theta = {x[2]:.3f} rad after {within} s: not near the upright")
    e_err = (furuta.pendulum_energy(p, x) - G) / G
    print(f"furuta swing-up: |theta| < 0.3 rad after {(i + 1) * dt:.3f} s, energy error {e_err:+.2%}, "
          f"max |phi| {arm:.2f} rad")
    assert abs(e_err) < 0.05 and arm < 1.5, (e_err, arm)


def test_swingup_pumps_in_the_right_direction():
    # Below the upright energy the law raises the pendulum's energy, above it lowers it (the sign
    # convention of theta against the twin's is what test_twin_body_positions_... checks).
    p = DEFAULT
    for x, sign in (((0.0, 0.0, 2.5, 3.0), +1), ((0.0, 0.0, 0.5, 12.0), -1)):
        e0 = furuta.pendulum_energy(p, x)
        y = rk4(p, np.array(x), furuta.swingup_torque(p, x, arm_kp=0.0, arm_kd=0.0), 1e-3)
        y_free = rk4(p, np.array(x), 0.0, 1e-3)
        gained = furuta.pendulum_energy(p, y) - furuta.pendulum_energy(p, y_free)
        assert sign * gained > 0, (x, e0, gained)
