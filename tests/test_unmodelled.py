"""Unmodelled dynamics on the MuJoCo plant: rail friction, hinge damping, end stops (off by default)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import nnsmc
from nnsmc.errors import InputError
from nnsmc.model import CartPoleParams, terms
from nnsmc.plants.mujoco_plant import STOP_NAMES, MujocoPlant, build_foreign_model, build_model
from nnsmc.report import friction
from nnsmc.report import video
from nnsmc.scenarios import scenario

PAPER = CartPoleParams()
DT = 0.001
CAPSULE = Path(__file__).resolve().parents[1] / "models" / "capsule_cartpole.xml"


def test_off_by_default():
    cfg = nnsmc.resolve(plant="mujoco")
    assert all(cfg.mujoco[k].value is None for k in ("rail_friction", "hinge_damping", "end_stops"))
    model = build_model(PAPER)
    assert not model.dof_frictionloss.any() and not model.dof_damping.any()
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT  # the twin has no contacts at all
    assert model.npair == 0 and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, STOP_NAMES[0]) < 0
    res = nnsmc.run(nnsmc.resolve(plant="mujoco", run_values={"duration": 0.1}))
    assert "contact_force" not in res.columns and "end_stop_contact_time" not in res.metrics


@pytest.mark.parametrize("name", ["rail_friction", "hinge_damping", "end_stops"])
def test_the_analytic_plant_refuses_them(name):
    with pytest.raises(InputError, match="MuJoCo plant"):
        nnsmc.resolve(plant="analytic", sets={name: "1.0"})
    if name != "end_stops":  # zero is the analytic model itself
        nnsmc.resolve(plant="analytic", sets={name: "0"})


def test_parameters_land_in_the_model():
    model = build_model(PAPER, rail_friction=12.5, hinge_damping=0.3)
    assert list(model.dof_frictionloss) == [12.5, 0.0] and list(model.dof_damping) == [0.0, 0.3]
    fm, ident = build_foreign_model(CAPSULE, rail_friction=3.0, hinge_damping=0.05)
    assert fm.dof_frictionloss[ident.slider_dof] == 3.0 and fm.dof_damping[ident.hinge_dof] == 0.05
    assert fm.dof_damping[ident.slider_dof] == 0.02  # the file's own slider damping is kept
    with pytest.raises(InputError):
        build_model(PAPER, rail_friction=-1.0)


def _hanging_push(force: float, friction_n: float, steps: int = 500) -> np.ndarray:
    with MujocoPlant(PAPER, scenario("none"), DT, rail_friction=friction_n) as plant:
        plant.reset((0.0, 0.0, math.pi, 0.0))  # hanging at rest: the pole stays put
        ys = []
        for _ in range(steps):
            plant.step(force)
            ys.append(plant.state()[:2])
    return np.array(ys)


def test_rail_friction_is_coulomb_friction():
    """A hanging pendulum's cart with 20 N of rail friction: a 15 N push barely moves it (MuJoCo's
    friction is a soft constraint: the cart creeps at 0.8 mm/s, 0.39 mm in 0.5 s, against 94 mm
    without friction); a 30 N push accelerates it at (30 − 20)/M (hanging: θ̈ = 0 at the start) to 2 %."""
    still = _hanging_push(15.0, 20.0)
    free = _hanging_push(15.0, 0.0)
    assert np.max(np.abs(still[:, 0])) < 1e-3 and np.max(np.abs(still[:, 0])) < np.max(np.abs(free[:, 0])) / 100
    moving = _hanging_push(30.0, 20.0, steps=20)
    a0 = moving[0, 1] / DT
    assert a0 == pytest.approx(10.0 / PAPER.M, rel=0.02)


def test_hinge_damping_is_a_viscous_torque():
    """qacc with damping c equals eq. 2 plus M⁻¹ (0, −c θ̇), at random states (1e-9)."""
    c = 0.4
    model = build_model(PAPER, hinge_damping=c)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for y, yd, th, thd, u in rng.uniform([-1, -1, -1, -3, -20], [1, 1, 1, 3, 20], size=(20, 5)):
        data.qpos[:] = (y, th)
        data.qvel[:] = (yd, thd)
        data.ctrl[0] = u
        mujoco.mj_forward(model, data)
        f1, f2, b1, b2 = terms(PAPER, th, thd)
        ml = PAPER.m * PAPER.lc
        Mq = np.array([[PAPER.M + PAPER.m, ml * math.cos(th)], [ml * math.cos(th), PAPER.hinge_inertia]])
        extra = np.linalg.solve(Mq, [0.0, -c * thd])
        np.testing.assert_allclose(data.qacc, [f1 + b1 * u + extra[0], f2 + b2 * u + extra[1]], rtol=1e-9, atol=1e-9)


def test_end_stops_stop_the_cart_through_contacts_and_show_in_the_trajectory():
    """smc-sat heads for yd = 2 with stops at |y| = 1.5 m: the cart stops at the stop (soft contact:
    a few mm of penetration), the contact appears in the columns n_contacts and contact_force."""
    cfg = nnsmc.resolve(plant="mujoco", controller="smc-sat", sets={"end_stops": "1.5", "duration": "3"})
    res = nnsmc.run(cfg)
    y = res.x[:, 0]
    ok = np.isfinite(y)
    assert np.max(y[ok]) < 1.5 + 0.01
    assert res.columns[-2:] == ("n_contacts", "contact_force")
    n, f = res.column("n_contacts"), res.column("contact_force")
    hit = np.nan_to_num(n) > 0
    assert hit.any() and np.all(y[hit] > 1.49)  # contacts only at the stop
    assert np.all(np.nan_to_num(f[~hit]) == 0.0) and np.nanmax(f) > 0.0
    first = res.metrics["end_stop_contact_time"]
    assert first == pytest.approx(float(res.t[np.argmax(hit)])) and 1.5 < first < 2.5
    assert res.metrics["contact_force_max"] == pytest.approx(np.nanmax(f))


def test_end_stop_geometry_and_only_cart_stop_contacts():
    model = build_model(PAPER, end_stops=1.0)
    assert model.npair == 2 and not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(model)
    for y, touching in ((0.0, False), (0.9, False), (-0.999, False), (1.002, True), (-1.002, True)):
        data.qpos[:] = (y, 2.5)  # any pole angle: the pole never touches anything
        mujoco.mj_forward(model, data)
        assert (data.ncon > 0) == touching, y
        for i in range(data.ncon):
            names = {model.geom(data.contact[i].geom1).name, model.geom(data.contact[i].geom2).name}
            assert names & set(STOP_NAMES) and "cart" in names


def test_end_stops_on_a_foreign_model():
    model, _ = build_foreign_model(CAPSULE, end_stops=0.5)
    data = mujoco.MjData(model)
    data.qpos[:] = (0.51, 0.0)
    mujoco.mj_forward(model, data)
    assert data.ncon > 0
    data.qpos[:] = (0.49, 0.0)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0


def test_end_stop_run_in_the_video_caption(tmp_path, run_cli):
    out = tmp_path / "run"
    status, stdout, _ = run_cli("run", "--plant", "mujoco", "--controller", "smc-sat", "--set", "end_stops=1.5",
                                "--duration", "2.5", "--out", out)
    assert status == 1  # the pendulum falls after the hit
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["mujoco_plant"]["end_stops"] == {"value": 1.5, "source": "user"}
    rec = video.RunRecord.from_dir(out)
    job = video.make_job([rec], video.VideoSettings(width=160, height=120), times=np.array([0.5, 2.0]))
    panel = job.panels[0]
    assert panel.end_stops == 1.5 and panel.contact[0] == 0.0 and panel.contact[1] > 0.0
    lines, _ = video.caption_lines(panel, 1, 2.0)
    assert any(line.startswith("end stop hit: contact force") for line in lines)


def test_converged_is_the_default_criterion():
    good = nnsmc.run(nnsmc.resolve(plant="mujoco", controller="smc-sat", run_values={"duration": 8}))
    assert friction.converged(good)
    far = nnsmc.run(nnsmc.resolve(plant="mujoco", controller="smc-sat", run_values={"duration": 2}))
    assert not friction.converged(far)  # still 0.3 m short over the last quarter


def test_friction_section_plumbing(tmp_path, monkeypatch):
    """The section with one controller, one halving and short runs (the real one: ~25 s on 2 cores)."""
    monkeypatch.setattr(friction, "CONTROLLERS", ("lqr",))
    monkeypatch.setattr(friction, "BISECTION_STEPS", 1)
    monkeypatch.setattr(friction, "FRICTION_GRID", (1.0,))
    monkeypatch.setattr(friction, "DAMPING_GRID", (0.01,))
    monkeypatch.setattr(friction, "DURATION", 10.0)
    out = str(tmp_path)
    runs = lambda: [friction._task(j) for j in [("friction", "lqr", out), ("damping", "lqr", out),  # noqa: E731
                                               ("endstop", "smc-sat", out)]]
    monkeypatch.setattr(video, "render_run", lambda *a, **k: (_ for _ in ()).throw(video.RenderError("skipped")))
    md, made = friction.friction_section(tmp_path, workers=1, runs=runs)
    assert "| lqr |" in md and "tolerated rail friction" in md and "No video: skipped" in md
    for name, _ in made:
        assert (tmp_path / name).is_file()
    assert (tmp_path / "runs" / "smc-sat-endstops-mujoco" / "trajectory.csv").is_file()
