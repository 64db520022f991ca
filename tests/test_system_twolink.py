"""The pendubot and the acrobot (nnsmc.systems.pendubot, .acrobot) against a sympy Lagrangian, their
MuJoCo twins and themselves: every check once, for both (the shared references, sympy derivation, RK4
of terms_closed and the twins' runs, are in tests/twolink_checks.py).  Measured numbers are in
docs/systems/twolink.md.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

import twolink_checks as tc
from nnsmc.errors import InputError, ModelError
from nnsmc.systems import acrobot, pendubot

IDS = ["default", "mass x1.25", "other"]


def _case(name, module, perm, actuated, passive, coordinates, x0, shape_state):
    default = module.Params()
    other = module.Params(m1=1.0, m2=2.0, L1=0.5, L2=0.7, l1=0.1, l2=0.45, J1=0.02, J2=0.0, g=9.0)  # J2 = 0: a point mass
    return SimpleNamespace(name=name, module=module, perm=perm, actuated=actuated, passive=passive,
                           coordinates=coordinates, x0=np.array(x0), shape_state=np.array(shape_state), default=default,
                           cases={"default": default, "mass x1.25": default.scaled(1.25), "other": other})


CASES = {
    # (actuated, passive) in joint order; x0: q1 = 0.3, q2 = -0.2 rad from upright, at rest, in x's order
    "pendubot": _case("pendubot", pendubot, (0, 1), "shoulder", "elbow", ["q1", "q1_dot", "q2", "q2_dot"],
                      [0.3, 0.0, -0.2, 0.0], [0.4, 0.0, 0.9, 0.0]),
    "acrobot": _case("acrobot", acrobot, (1, 0), "elbow", "shoulder", ["q2", "q2_dot", "q1", "q1_dot"],
                     [-0.2, 0.0, 0.3, 0.0], [0.9, 0.0, 0.4, 0.0]),
}


@pytest.fixture(params=list(CASES))
def S(request):
    return CASES[request.param]


def test_interface(S):
    assert S.module.NAME == S.name
    assert [name for name, _ in S.module.COORDINATES] == S.coordinates
    assert set(S.module.PARAMS) == {f.name for f in S.module.Params.__dataclass_fields__.values()}
    assert all(decl.source in ("paper", "chosen") and decl.doc for decl in S.module.PARAMS.values())
    assert set(S.module.MASS_NAMES) == {"m1", "m2", "J1", "J2"}
    assert S.module.U_MAX == 6.0
    model, _ = tc.twin(S.module, S.default)
    # QPOS addresses the actuated and the passive joint; the only motor drives the actuated one
    joint = {model.joint(j).name: model.jnt_qposadr[j] for j in range(model.njnt)}
    assert S.module.QPOS == (joint[S.actuated], joint[S.passive])
    assert model.nu == 1 and model.joint(model.actuator_trnid[0, 0]).name == S.actuated
    assert model.actuator_gear[0, 0] == 1.0 and not model.actuator_ctrllimited[0]
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and model.opt.timestep == 0.001
    assert np.all(model.dof_damping == 0) and np.all(model.dof_armature == 0) and np.all(model.dof_frictionloss == 0)


@pytest.mark.parametrize("which", IDS)
def test_derivation_matches_sympy_lagrangian(S, which):
    p = S.cases[which]
    # 1e-12 relative to the magnitude of the summed terms (f crosses zero); measured <= 9e-15.
    worst = tc.derivation_errors(S.module, p, S.perm)
    assert max(worst.values()) <= 1e-12, worst


@pytest.mark.parametrize("which", IDS)
def test_twin_body_positions_match_the_lagrangian(S, which):
    p = S.cases[which]
    # 1e-12 m: MuJoCo's forward kinematics and the sympy positions are a few roundings each
    assert tc.position_errors(S.module, p) <= 1e-12


def test_upright_and_hinge_sign(S):
    # equilibrium: x = 0, u = 0 gives zero accelerations; the twin's links point up at qpos = 0
    assert S.module.terms_closed(*S.module.constants(S.default), 0.0, 0.0, 0.0, 0.0)[:2] == (0.0, 0.0)
    model, data = tc.twin(S.module, S.default)
    data.qpos[:] = [0.5, 0.3]  # shoulder, elbow (relative to link 1)
    mujoco.mj_kinematics(model, data)
    tip = data.geom_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tip")]
    L1, L2 = S.default.L1, S.default.L2
    assert tip[0] == pytest.approx(L1 * math.sin(0.5) + L2 * math.sin(0.8), rel=1e-12)
    assert tip[2] == pytest.approx(L1 * math.cos(0.5) + L2 * math.cos(0.8), rel=1e-12)


@pytest.mark.parametrize("which", IDS)
def test_twin_dynamics_match_the_analytic_model(S, which):
    p = S.cases[which]
    # 1e-9 relative (the brief); measured <= 2e-15 for the default links, 6e-11 for OTHER, whose
    # J2 = 0 the twin carries as MuJoCo's smallest inertia 1e-12 (twolink.POINT_INERTIA)
    worst = tc.twin_dynamics_errors(p)
    assert worst["M"] <= 1e-9 and worst["qacc"] <= 1e-9, worst


def test_linearise_matches_differences_of_terms_closed(S):
    # central differences with step 1e-6: truncation ~1e-12, rounding ~1e-10 of the entries
    A, B = S.module.linearise(S.default)
    k = S.module.constants(S.default)
    rhs = lambda x, u: np.array(tc.derivative(S.module, k, tuple(x), u))  # noqa: E731
    step = 1e-6
    A_fd = np.column_stack([(rhs(step * e, 0.0) - rhs(-step * e, 0.0)) / (2 * step) for e in np.eye(4)])
    B_fd = (rhs(np.zeros(4), step) - rhs(np.zeros(4), -step)) / (2 * step)
    assert np.allclose(A, A_fd, rtol=1e-8, atol=1e-8 * np.abs(A).max())
    assert np.allclose(B, B_fd, rtol=1e-8, atol=1e-8 * np.abs(B).max())
    assert np.max(np.linalg.eigvals(A).real) > 1.0  # the upright is unstable open loop


def test_terms_closed_compiles_under_numba(S):
    numba = pytest.importorskip("numba")
    compiled = numba.njit(cache=False)(S.module.terms_closed)
    k = S.module.constants(S.default)
    for x in tc.random_states(20, seed=4):
        want = np.array(S.module.terms_closed(*k, *x))
        got = np.array(compiled(*k, *x))
        assert np.allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())


def test_open_loop_twin_matches_rk4_of_terms_closed(S):
    # 5 s at 1 ms from a tilted start under a 0.5 N m, 0.5 Hz sine: the links fall and swing
    # through chaotic motion, yet the two RK4s differ only by rounding (measured 2e-11 pendubot, 6e-10 acrobot).
    u = lambda t: 0.5 * math.sin(math.pi * t)  # noqa: E731
    ours = tc.rk4_run(S.module, S.default, S.x0, u, 0.001, 5000)
    twin = tc.twin_run(S.module, S.default, S.x0, u, 0.001, 5000)
    err = np.abs(ours - twin).max(axis=0)
    print(f"{S.name} open loop, max |twin - rk4| per coordinate over 5 s: {err}")
    assert np.abs(ours[-1, [0, 2]] - S.x0[[0, 2]]).max() > 1.0  # it really moved
    assert err.max() <= 1e-6, err


def test_energy_is_conserved_without_input(S):
    # u = 0, 10 s of RK4 at 1 ms from a tilted start (rates reach 37 rad/s): the largest
    # |E - E0| / (theta4 + theta5) measured 2.3e-8 (ours and the twin's alike).
    drift = tc.energy_drift(S.module, S.default, S.x0)
    print(f"{S.name} energy drift over 10 s: {drift}")
    assert drift["rk4"] <= 1e-7 and drift["twin"] <= 1e-7, drift


@pytest.mark.parametrize("name, value", [("m1", -1.0), ("m2", 0.0), ("L1", -0.2), ("L2", math.nan), ("l2", -0.1),
                                         ("J1", -1e-3), ("g", math.inf), ("m1", math.nan), ("l1", "0.2"),
                                         ("J2", True)])
def test_bad_parameters_raise_input_error(S, name, value):
    with pytest.raises(InputError, match=name):
        S.module.Params(**{name: value})


@pytest.mark.parametrize("changes", [dict(m1=1e200, l1=1e200),  # theta1 overflows
                                     dict(m2=1e-300, l2=1e-10, J2=0.0),  # theta2 underflows
                                     dict(l1=0.0, J1=0.0, J2=0.0)])  # det M = 0 at q2 = 0
def test_unsteppable_parameters_raise_input_error(S, changes):
    with pytest.raises(InputError, match="two-link plant"):
        S.module.Params(**changes)


def test_scaled_multiplies_masses_and_inertias_only(S):
    p = S.default.scaled(1.5)
    for name, value in S.default.as_dict().items():
        assert getattr(p, name) == pytest.approx(value * (1.5 if name in S.module.MASS_NAMES else 1.0), rel=1e-15)
    assert isinstance(p, S.module.Params)
    # the twin's mass matrix really changes (editing the spec, then compiling)
    x = S.shape_state  # shoulder 0.4, elbow 0.9 rad, in the system's order
    full, full15 = np.zeros((2, 2)), np.zeros((2, 2))
    for p_, out in ((S.default, full), (p, full15)):
        model, data = tc.twin(S.module, p_)
        tc.set_state(S.module, data, x)
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, out)
    assert np.allclose(full15, 1.5 * full, rtol=1e-12)
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(InputError, match="mass_scale"):
            S.default.scaled(bad)


def test_apply_params_refuses_a_model_without_the_links(S):
    spec = mujoco.MjSpec.from_file(str(tc.MODELS / "cartpole.xml"))
    with pytest.raises(ModelError, match="link1"):
        S.module.apply_params(spec, S.default)


def test_bad_state_raises_input_error(S):
    with pytest.raises(InputError, match="x ="):
        S.module.energy(S.default, (0.0, math.nan, 0.0, 0.0))
    with pytest.raises(InputError, match="x ="):
        S.module.mass_matrix(S.default, (0.0, 0.0))


def test_pendubot_swingup_from_hanging_reaches_upright_under_u_max():
    # From hanging at rest (q1 = pi, q2 = 0; the law kicks by itself, wrap(q1) = pi) into
    # |q1|, |q2| < 0.3 rad with |q1'|, |q2'| < 2 rad/s: measured 4.571 s, peak 4.66 N m (the law
    # never saturates), E - E_top = -0.015 J on entry.  The gains are relative to theta1 and
    # E_top, so other mass scales take the same path with the torque scaled.
    gain = pendubot.SWINGUP_GAINS["gain"].default
    hanging = (math.pi, 0.0, 0.0, 0.0)
    runs = {}
    for scale in (1.0, 1.2):
        p = pendubot.Params().scaled(scale)
        runs[scale] = tc.first_entry(pendubot, p, hanging, lambda x: pendubot.swingup_torque(p, x, gain, pendubot.U_MAX),
                                     seconds=8.0, rate=2.0)
    print(f"pendubot swing-up: {runs}")
    assert runs[1.0]["time"] is not None and runs[1.0]["time"] <= 5.0, runs
    assert runs[1.0]["peak_torque"] <= pendubot.U_MAX
    assert runs[1.2]["time"] == pytest.approx(runs[1.0]["time"], abs=2e-3)
    assert runs[1.2]["peak_torque"] == pytest.approx(1.2 * runs[1.0]["peak_torque"], rel=1e-6)


@pytest.mark.parametrize("kwargs, word", [(dict(gain=1.0), "gain"), (dict(gain=-0.5), "gain"),
                                          (dict(u_max=0.0), "u_max"), (dict(wv=math.nan), "wv")])
def test_pendubot_swingup_refuses_bad_gains(kwargs, word):
    args = dict(gain=0.5, u_max=pendubot.U_MAX) | kwargs
    with pytest.raises(InputError, match=word):
        pendubot.swingup_torque(pendubot.Params(), (math.pi, 0.0, 0.0, 0.0), **args)


def test_acrobot_swingup_from_hanging_reaches_upright_under_u_max():
    # From hanging (q1 = pi, q2 = 0) with a nudge q1' = 0.01 rad/s (the hanging rest is an
    # equilibrium of the law: every term vanishes there) into |q1|, |q2| < 0.3 rad with
    # |q1'|, |q2'| < 2 rad/s: measured 3.391 s, the torque saturated at U_MAX = 6 N m on the
    # way, E - E_top = -0.03 J on entry.
    gain = acrobot.SWINGUP_GAINS["gain"].default
    hanging = (0.0, 0.0, math.pi, 0.01)  # (q2, q2', q1, q1')
    run = tc.first_entry(acrobot, acrobot.Params(), hanging, lambda x: acrobot.swingup_torque(acrobot.Params(), x, gain, acrobot.U_MAX),
                         seconds=8.0, rate=2.0)
    print(f"acrobot swing-up: {run}")
    assert run["time"] is not None and run["time"] <= 4.0, run
    assert run["peak_torque"] <= acrobot.U_MAX
    # without the nudge's energy the law does nothing: the hanging rest is its equilibrium
    assert acrobot.swingup_torque(acrobot.Params(), (0.0, 0.0, math.pi, 0.0), gain, acrobot.U_MAX) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("kwargs, word", [(dict(gain=0.0), "gain"), (dict(u_max=-1.0), "u_max"),
                                          (dict(kp=math.inf), "kp")])
def test_acrobot_swingup_refuses_bad_gains(kwargs, word):
    args = dict(gain=10.0, u_max=acrobot.U_MAX) | kwargs
    with pytest.raises(InputError, match=word):
        acrobot.swingup_torque(acrobot.Params(), (0.0, 0.0, math.pi, 0.01), **args)
