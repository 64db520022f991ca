"""Any cart-pole MJCF as the MuJoCo plant (``--model``): identification, the qpos/ctrl mapping, control."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import nnsmc
from nnsmc.model import CartPoleParams
from nnsmc.plants.analytic import AnalyticPlant
from nnsmc.plants.identify import identify, identify_model
from nnsmc.plants.mujoco_plant import MujocoPlant, build_foreign_model, model_path
from nnsmc.runner import simulate
from nnsmc.scenarios import scenario

CAPSULE = Path(__file__).resolve().parents[1] / "models" / "capsule_cartpole.xml"
DT = 0.001


def capsule_hand_calculation() -> dict[str, float]:
    """The capsule pole (radius 0.02, segment 0.6 m from the hinge up, 0.8 kg) by hand: a
    cylinder and two hemispheres, the mass split by volume; the cart is the 5 kg box."""
    r, h, m = 0.02, 0.6, 0.8
    v_cyl, v_sph = math.pi * r * r * h, 4.0 / 3.0 * math.pi * r**3
    m_cyl, m_hemi = m * v_cyl / (v_cyl + v_sph), 0.5 * m * v_sph / (v_cyl + v_sph)
    d_hemi = h / 2 + 3 * r / 8  # hemisphere COM from the capsule's centre
    J = m_cyl * (3 * r * r + h * h) / 12 + 2 * (83 / 320 * m_hemi * r * r + m_hemi * d_hemi**2)
    return {"M": 5.0, "m": m, "l": h / 2, "J": J, "L": (J + m * (h / 2) ** 2) / (m * h / 2)}


def test_twin_is_identified_exactly():
    p = identify(model_path()).params
    assert (p.M, p.m) == (20.0, 1.8)  # bit for bit
    assert p.g == pytest.approx(9.81, rel=1e-15) and p.lc == pytest.approx(0.3, rel=1e-14)
    assert p.J == pytest.approx(1e-12, rel=1e-9)  # the twin's bob inertia, which MuJoCo needs > 0
    assert p.L == pytest.approx(0.3, rel=1e-10)


def test_capsule_model_is_identified_to_1e_9():
    ident = identify(CAPSULE)
    hand = capsule_hand_calculation()
    p = ident.params
    for name, value in (("M", p.M), ("m", p.m), ("l", p.lc), ("J", p.J), ("L", p.L)):
        assert value == pytest.approx(hand[name], rel=1e-9, abs=0), name
    assert ident.hinge_sign == -1  # the hinge axis is reversed
    assert ident.upright_qpos == pytest.approx(0.0, abs=1e-12)
    assert (ident.slider, ident.hinge, ident.actuator) == ("rail", "pivot", "drive")
    assert (ident.gear, ident.ctrlrange, ident.u_max) == (5.0, (-10.0, 10.0), 50.0)
    assert (ident.slider_damping, ident.hinge_damping) == (0.02, 0.001)


def _undamped_capsule(tmp_path: Path) -> Path:
    text = CAPSULE.read_text().replace('damping="0.02"', 'damping="0"').replace('damping="0.001"', 'damping="0"')
    path = tmp_path / "capsule_undamped.xml"
    path.write_text(text)
    return path


def test_plant_maps_state_force_and_disturbances_of_a_reversed_hinge(tmp_path):
    """The undamped capsule on the MuJoCo plant against eq. 2 of its identified parameters on the
    analytic plant: open loop, a 20 N sine, the unmatched scenario (state-dependent terms on both
    dofs) and a push on the bob, 2 s.  Measured 6e-15; dropping the hinge sign from the
    disturbance alone makes it 15 rad (the pole falls)."""
    path = _undamped_capsule(tmp_path)
    p = identify(path).params
    sc = scenario("unmatched", push_force=5.0, push_time=0.5, push_duration=0.1, push_at="bob")
    from nnsmc.controllers.openloop import Sine

    x0 = (0.1, 0.0, 0.2, -0.3)
    runs = []
    for plant in (AnalyticPlant(p, sc, DT), MujocoPlant(p, sc, DT, model_file=path)):
        ctrl = Sine({"amplitude": 20.0, "omega": 3.0}, p, DT, 2.0)
        runs.append(simulate(plant, ctrl, x0, 2000, dt=DT, yd=2.0))
    a, b = runs
    assert not a.diverged and not b.diverged
    assert np.max(np.abs(a.x - b.x)) < 1e-8, np.max(np.abs(a.x - b.x), axis=0)


def test_reset_writes_the_reversed_hinge_and_ctrl_is_force_over_gear():
    with MujocoPlant(identify(CAPSULE).params, scenario("none"), DT, model_file=CAPSULE) as plant:
        plant.reset((0.25, -0.5, 0.125, 2.0))
        assert tuple(plant.data.qpos) == (0.25, -0.125) and tuple(plant.data.qvel) == (-0.5, -2.0)
        assert plant.state() == pytest.approx((0.25, -0.5, 0.125, 2.0), abs=1e-15)
        plant.step(20.0)
        assert plant.data.ctrl[0] == 4.0  # 20 N / gear 5
        plant.step(80.0)
        assert plant.data.ctrl[0] == 10.0  # 80 N asks for ctrl 16: clipped to the ctrlrange
        assert plant._saturated == 1


def test_mass_scale_scales_the_foreign_model():
    model, ident = build_foreign_model(CAPSULE, DT, mass_scale=1.2)
    base = identify(CAPSULE).params.scaled(1.2)
    assert ident.params.M == pytest.approx(base.M, rel=1e-12) and ident.params.m == pytest.approx(base.m, rel=1e-12)
    assert ident.params.J == pytest.approx(base.J, rel=1e-12)
    assert model.opt.timestep == DT and model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert identify_model(model).mass_matrix_rel_err < 1e-12  # mj_setConst: the mass matrix really changed


@pytest.mark.parametrize("controller", ["iansmc", "lqr"])
def test_a_controller_stabilises_the_capsule_model_from_0_1(controller):
    """The issue's must-show: the capsule model (distributed mass, reversed hinge, 50 N limit,
    joint damping the nominal model ignores) from θ = 0.1 to yd = 2 under the default criterion.
    Measured: iansmc late max |y − 2| 5.0 mm, max |θ| 0.157 rad; lqr 1.7e-9 m, 0.1 rad."""
    cfg = nnsmc.resolve(plant="mujoco", controller=controller, sets={"model": str(CAPSULE)})
    assert cfg.nominal["J"].source == "identified" and cfg.gains["u_max"].value == 50.0
    res = nnsmc.run(cfg)
    assert not res.diverged, res.reason
    late = res.t >= 15.0
    assert np.max(np.abs(res.x[late, 0] - 2.0)) <= 0.05
    assert np.max(np.abs(res.x[:, 2])) <= 0.5
    assert res.metrics["actuator_u_max"] == 50.0 and res.metrics["actuator_saturated_steps"] == 0


def test_saturation_is_reported():
    cfg = nnsmc.resolve(plant="mujoco", controller="sine", sets={"model": str(CAPSULE), "amplitude": "80",
                                                                 "omega": repr(2 * math.pi), "duration": "2"})
    res = nnsmc.run(cfg)
    m = res.metrics
    # two whole periods: |80 sin(2 pi t)| > 50 N for 1 - (2/pi) asin(5/8) of the time, 57 %
    assert m["actuator_saturated_fraction"] == pytest.approx(1 - 2 / math.pi * math.asin(50 / 80), abs=0.01)


def test_dm_control_cartpole_as_the_mujoco_plant():
    import dm_control

    path = Path(dm_control.__file__).parent / "suite" / "cartpole.xml"
    cfg = nnsmc.resolve(plant="mujoco", controller="lqr", run_values={"yd": 0.0, "duration": 5.0},
                        x0="0.05,0,0.03,0", sets={"model": str(path)})
    res = nnsmc.run(cfg)
    assert not res.diverged and abs(res.x[-1, 0]) < 0.01 and abs(res.x[-1, 2]) < 0.01


def test_cli_model_and_names(tmp_path, run_cli, one_line_error):
    out = tmp_path / "run"
    status, stdout, err = run_cli("run", "--plant", "mujoco", "--model", CAPSULE, "--slider", "rail", "--hinge", "pivot",
                                  "--actuator", "drive", "--controller", "smc-sat", "--duration", "4",
                                  "--set", "M=6", "--out", out)
    assert status == 0, (stdout, err)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["nominal_plant"]["M"] == {"value": 6.0, "source": "user"}  # --set still overrides the nominal
    assert cfg["nominal_plant"]["m"]["source"] == "identified"
    assert cfg["true_plant"]["M"] == 5.0  # the plant is the file
    ident = cfg["identified_model"]
    assert ident["hinge_sign"] == -1 and ident["hinge_damping"] == 0.001 and ident["slider_damping"] == 0.02
    assert "ignores the joint damping" in ident["note"]
    assert cfg["mujoco_plant"]["model"]["value"] == str(CAPSULE)
    one_line_error(*run_cli("run", "--plant", "mujoco", "--model", CAPSULE, "--hinge", "nope", "--out", tmp_path / "a"))
    one_line_error(*run_cli("run", "--plant", "mujoco", "--slider", "rail", "--out", tmp_path / "b"))
    one_line_error(*run_cli("run", "--plant", "mujoco", "--model", tmp_path / "missing.xml", "--out", tmp_path / "c"))


def test_analytic_plant_with_model_simulates_the_identified_parameters():
    cfg = nnsmc.resolve(plant="analytic", controller="lqr", sets={"model": str(CAPSULE), "duration": "1"})
    assert cfg.true_params() == identify(CAPSULE).params
    assert not nnsmc.run(cfg).diverged
