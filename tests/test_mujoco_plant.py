"""The MJCF twin (models/cartpole.xml) against eq. 1, and the plant's fault detection."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from nnsmc.crosscheck import dynamics_check
from nnsmc.errors import InputError, ModelError
from nnsmc.model import CartPoleParams, mass_matrix, terms
from nnsmc.plants.mujoco_plant import MujocoPlant, build_model, full_mass_matrix, load_spec, model_path
from nnsmc.runner import simulate
from nnsmc.scenarios import Scenario, scenario

PAPER = CartPoleParams()
DT = 0.001


def test_joint_layout_is_what_the_plant_assumes():
    model = build_model(PAPER)
    assert model.nq == 2 and model.nv == 2 and model.nu == 1
    assert model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "slider")] == 0
    assert model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "hinge")] == 1
    # No damping, armature or friction (they would make the twin differ from eq. 1).
    assert not model.dof_damping.any() and not model.dof_armature.any() and not model.dof_frictionloss.any()
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and model.opt.timestep == DT


@pytest.mark.parametrize("p", [PAPER, CartPoleParams(L=0.75)], ids=["L=0.3", "L=0.75"])
@pytest.mark.parametrize("y, theta", [(0.0, 0.4), (0.7, 0.4), (-1.5, -1.1), (2.0, 2.9)])
def test_hinge_sign_puts_bob_at_y_plus_L_sin_theta(p, y, theta):
    model = build_model(p)
    data = mujoco.MjData(model)
    data.qpos[:] = (y, theta)
    mujoco.mj_forward(model, data)
    pole = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "pole")
    bob = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "bob")
    expected = (y + p.L * math.sin(theta), 0.0, p.L * math.cos(theta))
    # Pure kinematics (one sin, one cos): 1e-12 m.
    np.testing.assert_allclose(data.xipos[pole], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data.geom_xpos[bob], expected, rtol=0, atol=1e-12)  # the visual bob too


def test_positive_force_pushes_cart_forward_at_upright():
    model = build_model(PAPER)
    data = mujoco.MjData(model)
    data.ctrl[0] = 10.0
    mujoco.mj_forward(model, data)
    _, _, b1, b2 = terms(PAPER, 0.0, 0.0)
    assert data.qacc[0] > 0 and data.qacc[1] < 0  # cart forward, pole tips backwards
    np.testing.assert_allclose(data.qacc, [10 * b1, 10 * b2], rtol=1e-9)


@pytest.mark.parametrize("p", [PAPER, PAPER.scaled(1.2), PAPER.scaled(0.8), CartPoleParams(J=0.01, l=0.2)],
                         ids=["paper", "mass x1.2", "mass x0.8", "distributed"])
def test_mass_matrix_and_qacc_agree_with_eq1(p):
    """100 random states and forces, seed 0 (the one ``nnsmc crosscheck`` uses).
    Measured (paper parameters): mass matrix 6.2e-12, qacc 1.2e-10; the floor is the
    bob's inertia of 1e-12 kg m² against m L² = 0.162 kg m²."""
    report = dynamics_check(p, n=100, seed=0)
    # 1e-9 relative: the MJCF bob differs from a point mass by 1e-12 kg m² only.
    assert report["mass_matrix_max_rel_err"] <= 1e-9, report
    assert report["qacc_max_rel_err"] <= 1e-9, report


@pytest.mark.parametrize("seed", range(10))
def test_qacc_agrees_with_eq1_relative_to_the_size_of_its_terms(seed):
    # dynamics_check divides by |qacc|, which can be arbitrarily close to 0 where
    # f + b u cancels; here the error is measured against |f| + |b u| instead, so that
    # the 1e-9 bound holds for every seed (measured: 1.2e-11 worst over these seeds).
    rng = np.random.default_rng(seed)
    for p in (PAPER, PAPER.scaled(0.8), PAPER.scaled(1.2)):
        model = build_model(p)
        data = mujoco.MjData(model)
        worst = 0.0
        for y, yd, th, thd, u in rng.uniform([-5, -5, -np.pi, -10, -50], [5, 5, np.pi, 10, 50], size=(100, 5)):
            data.qpos[:] = (y, th)
            data.qvel[:] = (yd, thd)
            data.ctrl[0] = u
            mujoco.mj_forward(model, data)
            f1, f2, b1, b2 = terms(p, th, thd)
            acc = np.array([f1 + b1 * u, f2 + b2 * u])
            scale = np.array([abs(f1) + abs(b1 * u), abs(f2) + abs(b2 * u)])
            worst = max(worst, float(np.max(np.abs(data.qacc - acc) / scale)))
        assert worst <= 1e-9, (p, worst)


def test_dynamics_check_passes_for_every_seed():
    assert dynamics_check(PAPER, n=100, seed=8)["qacc_max_rel_err"] <= 1e-9


def test_dynamics_check_detects_a_wrong_model():
    # The same comparison against parameters the model was not built with must fail loudly;
    # otherwise the test above would prove nothing.
    model = build_model(PAPER.scaled(1.2))
    data = mujoco.MjData(model)
    data.qpos[:] = (0.0, 0.3)
    mujoco.mj_forward(model, data)
    ref = np.array(mass_matrix(PAPER, 0.3))
    assert np.max(np.abs(full_mass_matrix(model, data) - ref) / np.abs(ref)) > 0.1


def test_build_model_with_other_params_changes_the_mass_matrix():
    other = CartPoleParams(M=10.0, m=3.0, L=0.5)
    th = 0.3
    mats = {}
    for name, p in (("paper", PAPER), ("other", other)):
        model = build_model(p)
        data = mujoco.MjData(model)
        data.qpos[:] = (0.0, th)
        mujoco.mj_forward(model, data)
        mats[name] = full_mass_matrix(model, data)
        # 1e-9 relative, as in the dynamics check.
        np.testing.assert_allclose(mats[name], mass_matrix(p, th), rtol=1e-9)
    # M+m: 21.8 -> 13, m L cos: 0.52 -> 1.43, m L²: 0.162 -> 0.75: every entry moves by > 30 %.
    assert np.all(np.abs(mats["other"] - mats["paper"]) > 0.3 * np.abs(mats["paper"]))


def test_build_model_sets_gravity_and_timestep():
    model = build_model(CartPoleParams(g=3.7), dt=2**-9, integrator="euler")
    assert model.opt.gravity[2] == -3.7 and model.opt.timestep == 2**-9
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    with pytest.raises(InputError):
        build_model(PAPER, dt=0.0)
    with pytest.raises(InputError):
        build_model(PAPER, integrator="implicit")


def test_packaged_model_loads():
    assert model_path().name == "cartpole.xml"
    assert load_spec().body("pole") is not None


BROKEN = {
    "unclosed tag": "<mujoco model='x'>\n  <worldbody>\n    <body name='cart'>\n</mujoco>\n",
    "not xml": "this is not an MJCF file\n",
    "unknown attribute": "<mujoco><worldbody><body name='cart' bogus='1'/></worldbody></mujoco>\n",
    "not a cart-pole": "<mujoco><worldbody><body name='box'><geom size='0.1'/></body></worldbody></mujoco>\n",
}


@pytest.mark.parametrize("text", BROKEN.values(), ids=BROKEN.keys())
def test_broken_mjcf_gives_one_line_model_error(tmp_path, text):
    path = tmp_path / "broken.xml"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        build_model(PAPER, path=path)
    msg = str(info.value)
    assert "\n" not in msg and msg.strip(), repr(msg)
    assert isinstance(info.value, InputError)  # the CLI maps it to exit status 2
    with pytest.raises(ModelError):
        MujocoPlant(PAPER, Scenario(), DT, path=path)


def test_missing_mjcf_gives_model_error(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        build_model(PAPER, path=tmp_path / "nope.xml")


def test_reset_and_state_map_x_to_qpos_qvel():
    plant = MujocoPlant(PAPER, Scenario(), DT)
    x0 = (0.25, -0.5, 0.125, 2.0)
    plant.reset(x0)
    assert plant.state() == x0
    assert tuple(plant.data.qpos) == (0.25, 0.125) and tuple(plant.data.qvel) == (-0.5, 2.0)
    plant.step(0.0)
    assert plant.state() != x0 and plant.fault() is None and plant.data.time == DT


def test_disturbance_enters_qacc_exactly():
    # The passive callback adds M(q) a as a generalised force, so qacc gains exactly a.
    sc = scenario("unmatched")
    rng = np.random.default_rng(11)
    with MujocoPlant(PAPER, sc, DT) as plant:
        plant.reset((0.0, 0.0, 0.0, 0.0))
        model, data = plant.model, plant.data
        for y, yd, th, thd, u, t in rng.uniform(-2, 2, size=(20, 6)):
            data.qpos[:] = (y, th)
            data.qvel[:] = (yd, thd)
            data.ctrl[0] = 10 * u
            data.time = abs(t) * 5
            mujoco.mj_forward(model, data)
            f1, f2, b1, b2 = terms(PAPER, th, thd)
            a_y, a_th = sc.accel(data.time, y, yd, th, thd)
            # 1e-9 relative (as the dynamics check), with a 1e-9 floor for tiny accelerations.
            np.testing.assert_allclose(data.qacc, [f1 + b1 * 10 * u + a_y, f2 + b2 * 10 * u + a_th],
                                       rtol=1e-9, atol=1e-9)
    from nnsmc.plants import mujoco_disturbance

    assert mujoco_disturbance.installed()  # the compiled callback holds libmujoco's slot
    assert mujoco.get_mjcb_passive() is None  # and no Python callback was left behind


def test_the_callback_leaves_a_data_without_its_marker_alone():
    # the callback is process-wide: a data whose userdata lacks the marker (another model, a reset
    # data) must step exactly as with no callback at all
    from nnsmc.plants import mujoco_disturbance

    mujoco_disturbance.ensure_installed()
    model = build_model(PAPER)
    runs = []
    slot = mujoco_disturbance._global()
    ours = slot.value
    for installed in (True, False):
        slot.value = ours if installed else None
        data = mujoco.MjData(model)
        data.qpos[:] = (0.0, 0.1)
        for k in range(300):
            data.ctrl[0] = 5.0 * math.sin(2.0 * k * DT)
            mujoco.mj_step(model, data)
        runs.append((data.qpos.copy(), data.qvel.copy()))
    slot.value = ours
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_perturbed_plants_share_the_callback_each_with_its_own_scenario():
    # one compiled callback, the parameters in each data's userdata: two plants stepped in turn
    # (as a sweep's trials are) each follow their own analytic plant
    from nnsmc.plants.analytic import AnalyticPlant

    scens = [scenario("matched"), scenario("unmatched", d2_phase=1.0, push_force=40.0, push_time=0.2,
                                           push_at="bob")]
    plants = [MujocoPlant(PAPER.scaled(1.2), sc, DT) for sc in scens]
    refs = [AnalyticPlant(PAPER.scaled(1.2), sc, DT) for sc in scens]
    for p in plants + refs:
        p.reset((0.0, 0.0, 0.1, 0.0))
    for k in range(600):
        u = 3.0 * math.sin(2.0 * k * DT)
        for p in plants + refs:
            p.step(u)
    for p, r in zip(plants, refs):
        assert np.max(np.abs(np.subtract(p.state(), r.state()))) < 1e-9
        p.close()
    moved = np.subtract(plants[0].state(), plants[1].state())
    assert np.max(np.abs(moved)) > 1e-2  # the two scenarios really differ


def test_a_push_at_a_stage_boundary_starts_at_the_same_stage_on_both_plants():
    # MuJoCo's stage times are k dt + (0, dt/2, dt/2, dt) exactly (time set to k dt before a step):
    # a push that starts at a half step, after 10 000 steps, starts at the same stage as analytically
    from nnsmc.plants.analytic import AnalyticPlant

    sc = scenario("none", push_force=25.0, push_time=10.0005, push_duration=0.0015)
    mj, an = MujocoPlant(PAPER, sc, DT), AnalyticPlant(PAPER, sc, DT)
    for p in (mj, an):
        p.reset((0.0, 0.0, 0.0, 0.0))  # at rest upright: only the push moves it
    for k in range(10_003):
        mj.step(0.0)
        an.step(0.0)
    mj.close()
    assert an.state()[1] > 1e-3  # the push happened
    assert abs(mj.state()[1] - an.state()[1]) < 1e-9


def test_a_python_passive_callback_of_the_users_is_not_replaced():
    mujoco.set_mjcb_passive(lambda m, d: None)
    try:
        with pytest.raises(InputError, match="another mjcb_passive"):
            MujocoPlant(PAPER, scenario("matched"), DT).reset((0.0, 0.0, 0.1, 0.0))
    finally:
        mujoco.set_mjcb_passive(None)


def test_building_a_model_while_a_perturbed_plant_is_active():
    with MujocoPlant(PAPER, scenario("matched"), DT) as first:
        first.reset((0.0, 0.0, 0.1, 0.0))
        build_model(PAPER)
        first.step(1.0)
        assert first.fault() is None


class Corrupter:
    """Open-loop u = 0 controller that corrupts MuJoCo's state when called at step ``k``."""

    stabilising = False
    signal_names = ()
    signals = ()

    def __init__(self, plant: MujocoPlant, k: int, what: str) -> None:
        self.plant, self.k, self.what = plant, k, what

    def reset(self) -> None:
        pass

    def __call__(self, t: float, x) -> float:
        if round(t / DT) == self.k:
            if self.what == "qvel":
                self.plant.data.qvel[1] = 1e12
            else:
                self.plant.data.qpos[1] = math.nan
        return 0.0


@pytest.mark.parametrize("what, warning", [("qvel", "BADQVEL"), ("qpos", "BADQPOS")])
@pytest.mark.parametrize("k", [1, 100])
def test_mujoco_auto_reset_is_reported_as_divergence(what, warning, k):
    # MuJoCo resets a bad state to the initial one (time back to 0) and carries on;
    # the plant must notice and the runner must stop at the step that was corrupted.
    plant = MujocoPlant(PAPER, Scenario(), DT)
    result = simulate(plant, Corrupter(plant, k, what), (0.0, 0.0, 0.1, 0.0), 300, dt=DT, yd=2.0)
    assert result.diverged
    assert warning in result.reason, result.reason
    assert result.metrics["t_fail"] == (k + 1) * DT      # the step from t_k to t_k+1 failed
    assert len(result.t) == k + 2
    assert np.all(np.isnan(result.x[-1]))                # the reset state is not passed off as data
    assert np.all(np.isfinite(result.x[:-1]))


@pytest.mark.parametrize("what", ["qvel", "qpos"])
def test_mujoco_auto_reset_on_first_step_is_reported(what):
    plant = MujocoPlant(PAPER, Scenario(), DT)
    result = simulate(plant, Corrupter(plant, 0, what), (0.0, 0.0, 0.1, 0.0), 50, dt=DT, yd=2.0)
    assert result.diverged and result.metrics["t_fail"] == DT


def test_force_beyond_mujoco_limit_is_not_silently_zeroed(recorder):
    ctrl = recorder(force=lambda k, t, x: 1e11 if k >= 10 else 0.0)
    result = simulate(MujocoPlant(PAPER, Scenario(), DT), ctrl, (0.0, 0.0, 0.1, 0.0), 50, dt=DT, yd=2.0)
    assert result.diverged
    assert "BADCTRL" in result.reason and result.metrics["t_fail"] == 11 * DT  # the step with u = 1e11
