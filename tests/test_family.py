"""The underactuated family through the whole harness (issue 14): every system's compiled dynamics
against its own module's closed form, its twin against its analytic model through ``nnsmc crosscheck``,
and the paper's controllers in closed loop on both plants from each system's documented start."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from nnsmc import kernels, resolve, systems
from nnsmc.crosscheck import crosscheck
from nnsmc.runner import run

FAMILY = ("crane", "furuta", "pendubot", "acrobot")
CONTROLLERS = ("smc-sat", "iansmc", "nnsmc", "stsmc", "lqr")
# success after 20 s from the default start (docs/systems/README.md): the actuated coordinate's late
# error and the passive coordinate's largest excursion, in the coordinates' own units
LATE_ERROR = 0.01
PASSIVE_MAX = 0.8


@pytest.mark.parametrize("name", ("cartpole",) + FAMILY)
def test_compiled_dynamics_solve_the_modules_mass_matrix_and_bias(name):
    # the compiled core's accelerations (kernels.system_terms, the one closed form) satisfy
    # M(q) xdd + h = (u, 0) with the module's own M and h (written independently, from the Lagrangian)
    s = systems.get(name)
    p = s.nominal()
    rng = np.random.default_rng(1)
    for x in rng.uniform(-2.0, 2.0, size=(50, 4)):
        ours = s.terms(p, x)
        if hasattr(s.mod, "bias"):
            M, h = s.mass_matrix(p, x), np.asarray(s.mod.bias(p, x))
            for u in (0.0, 1.3):
                acc = np.array([ours[0] + ours[2] * u, ours[1] + ours[3] * u])
                np.testing.assert_allclose(M @ acc + h, [u, 0.0], atol=1e-9 * (1 + np.abs(M).max() * np.abs(acc).max()))


@pytest.mark.parametrize("name", FAMILY)
def test_twin_agrees_with_the_analytic_model_open_loop_and_in_its_dynamics(name):
    report = crosscheck(system=name, seed=3)
    assert report["passed"], json.dumps(report["dynamics"])
    open_loop = report["trajectories"][:5]
    assert all(r["max_abs_dy"] <= 1e-6 and r["max_abs_dtheta"] <= 1e-6 for r in open_loop)
    # the free motion really moves: a test from rest at the equilibrium would compare zeros
    lo, hi = open_loop[0]["theta_range"]
    assert hi - lo >= 0.05


@pytest.mark.parametrize("name", FAMILY)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_paper_controllers_hold_every_system_on_both_plants(name, controller):
    runs = {}
    for plant in ("analytic", "mujoco"):
        cfg = resolve(system=name, plant=plant, controller=controller)
        runs[plant] = run(cfg)
        m = runs[plant].metrics
        assert not m["diverged"], runs[plant].reason
        assert m["y_err_late_max"] <= LATE_ERROR and m["theta_max"] <= PASSIVE_MAX, m
    a, b = (runs[p].metrics for p in ("analytic", "mujoco"))
    assert a["y_err_late_max"] == pytest.approx(b["y_err_late_max"], rel=1e-6, abs=1e-9)
    assert a["theta_max"] == pytest.approx(b["theta_max"], rel=1e-9)


def test_trajectory_columns_are_the_systems_coordinates(tmp_path):
    from nnsmc.cli import main

    out = tmp_path / "r"
    assert main(["run", "--system", "acrobot", "--controller", "smc-sat", "--duration", "0.1", "--out", str(out)]) == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["t", "q2", "q2_dot", "q1", "q1_dot", "u"]  # actuated elbow first, the paper's order
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["system"] == "acrobot" and cfg["design"] == "auto"
    assert set(cfg["nominal_plant"]) == set(systems.get("acrobot").params)


def test_acrobot_twin_steps_compiled_with_its_joints_swapped():
    # the acrobot's actuated elbow is qpos[1]: the MuJoCo plant maps it and still runs compiled stretches
    from nnsmc.plants.mujoco_plant import MujocoPlant

    cfg = resolve(system="acrobot", plant="mujoco", controller="smc-sat", run_values={"duration": 0.5})
    plant = MujocoPlant.from_config(cfg)
    assert plant.compiles
    plant.reset((0.1, 0.2, 0.3, 0.4))
    assert plant.state() == pytest.approx((0.1, 0.2, 0.3, 0.4))
    assert tuple(plant.data.qpos) == pytest.approx((0.3, 0.1)) and tuple(plant.data.qvel) == pytest.approx((0.4, 0.2))
    plant.close()


@pytest.mark.parametrize("name", FAMILY)
def test_auto_design_is_admissible_and_the_default(name):
    from nnsmc.surface import Surface, admissibility

    cfg = resolve(system=name, controller="smc-sat")
    assert cfg.design == "auto"
    verdict = admissibility(Surface.from_params(cfg.controller_params()), cfg.nominal_params())
    assert verdict["stable"] and verdict["gain_at_upright"] > 0


def test_cartpole_keeps_its_design_and_offers_auto():
    from nnsmc.surface import Surface, admissibility

    default = resolve(controller="smc-sat")
    assert default.design == "default" and default.controller_params()["alpha1"] == -1.0
    auto = resolve(controller="smc-sat", design="auto")
    v = admissibility(Surface.from_params(auto.controller_params()), auto.nominal_params())
    assert v["stable"]
    assert auto.controller_params()["c1"] != default.controller_params()["c1"]


@pytest.mark.parametrize("args, message", [
    (dict(system="tokamak"), "unknown system 'tokamak'"),
    (dict(system="pendubot", run_values={"yd": 0.3}), "only yd = 0 is an equilibrium"),
    (dict(system="furuta", sets={"push_force": 1.0}), "push_force is defined for a cart and a bob"),
    (dict(system="furuta", design="paper", controller="smc"), "unknown design 'paper'"),
    (dict(system="furuta", sets={"m_p": -1.0}), "m_p = -1.0 is not allowed"),
])
def test_bad_family_input_is_one_line(args, message):
    from nnsmc.errors import InputError

    with pytest.raises(InputError, match=message.replace("(", r"\(").replace("'", "'")):
        resolve(**args)


def test_scenarios_scale_with_the_systems_rate():
    cp, fu = systems.get("cartpole"), systems.get("furuta")
    assert cp.scenario_scale == (1.0, 1.0)
    matched_cp, matched_fu = cp.scenario_preset("matched"), fu.scenario_preset("matched")
    from nnsmc.placement import system_rate

    ratio = system_rate(*fu.linearise(fu.nominal()))[0] ** 2 / system_rate(*cp.linearise(cp.nominal()))[0] ** 2
    assert matched_fu["d1"][0] == pytest.approx(matched_cp["d1"][0] * ratio, rel=1e-8)
    assert matched_fu["d2_amp"][1] == "chosen" and matched_cp["d2_amp"][1] == "paper"
    assert math.isclose(matched_fu["d2_omega"][0], matched_cp["d2_omega"][0])


def test_systems_command_lists_every_system(capsys):
    from nnsmc.cli import main

    assert main(["systems", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert list(info) == list(systems.SYSTEMS)
    for name, d in info.items():
        assert len(d["coordinates"]) == 4 and all(c["unit"] for c in d["coordinates"])
        assert d["equilibrium"]["x"] == [0.0, 0.0, 0.0, 0.0]
        assert all(p["source"] in ("paper", "chosen") for p in d["parameters"].values())
    assert info["furuta"]["input"]["unit"] == "N m"


@pytest.mark.parametrize("name", FAMILY)
@pytest.mark.parametrize("plant", ("analytic", "mujoco"))
def test_sweeps_over_each_systems_parameters_run_batched_and_replay(name, plant):
    # a disturbed sweep over the system's first mass parameter, batched in the compiled engine, and the
    # --index replay (nnsmc run's single trial) gives the same metrics
    from nnsmc.sweep.batch_controllers import compiled_law_of
    from nnsmc.sweep.replay import replay
    from nnsmc.sweep.spec import load_spec

    mass = systems.get(name).mass_names[0]
    base = systems.get(name).params[mass].default
    spec = load_spec(None, controllers=["smc-sat"], plant=plant, system=name, n=4, scenario="matched",
                     sets=["duration=2"], randomize=[f"{mass}=uniform:{0.9 * base},{1.1 * base}"])
    assert spec.system == name and compiled_law_of("smc-sat")
    drawn = [spec.trial(i).sampled[mass] for i in range(4)]
    assert len(set(drawn)) == 4 and all(0.9 * base <= v <= 1.1 * base for v in drawn)
    info = replay(spec, "smc-sat", 2)  # 2 s: not yet settled (the crane is still carrying); equality is the point
    assert not info["batched"]["diverged"] and info["batched"]["effort"] > 0
    assert info["max_relative_difference"] <= 1e-9
    assert getattr(spec.trial(2).params, mass) == drawn[2]


def test_family_section_of_the_reproduction(tmp_path, monkeypatch):
    # every controller x every system x the three scenarios on both plants, a table a reader can trust,
    # a video per system and the poster strip (short runs here; the reproduction runs 20 s)
    from nnsmc.report import family

    monkeypatch.setattr(family, "VIDEO_END", 0.2)
    text, files = family.family_section(tmp_path, workers=1, videos=True, duration=1.0)
    rows = json.loads((tmp_path / "family.json").read_text())
    assert len(rows) == len(systems.SYSTEMS) * len(family.CONTROLLERS) * len(family.SCENARIOS) * 2
    assert {r["system"] for r in rows} == set(systems.SYSTEMS)
    for r in rows:  # the row's verdict is the criterion applied to its own numbers
        ok = (not r["diverged"] and r["y_err_late_max"] <= family.LATE_ERROR and r["theta_max"] <= family.PASSIVE_MAX)
        assert r["success"] == ok
    assert "| controller | cartpole | crane | furuta | pendubot | acrobot |" in text
    assert ("figures/family_strip.png" in [f for f, _ in files]) and (tmp_path / "figures" / "family_strip.png").is_file()
    for name in systems.SYSTEMS:
        assert (tmp_path / "videos" / f"family_{name}.mp4").stat().st_size > 1000
    assert not list((tmp_path / "figures").glob("*_tile.png"))  # the tiles are gone once the strip is made


FOREIGN = Path(__file__).resolve().parent / "data" / "family"


@pytest.mark.parametrize("name, file", [("crane", "crane_gantry.xml"), ("furuta", "furuta_rotated.xml"),
                                        ("acrobot", "acrobot_side.xml"), ("pendubot", "pendubot_hanging.xml")])
def test_any_mjcf_of_the_kind_runs_on_both_plants(name, file):
    # another MJCF of the system's kind (other names, reversed axes, an offset equilibrium, gear != 1) is
    # identified and stepped in nnsmc's convention: without joint damping the MuJoCo run is the analytic
    # model of the identified parameters; the damped pendubot differs only by its damping, which is reported
    results = {}
    for plant in ("analytic", "mujoco"):
        cfg = resolve(system=name, plant=plant, controller="smc-sat", sets={"model": str(FOREIGN / file)},
                      run_values={"duration": 5.0})
        assert cfg.identification.system == name
        results[plant] = run(cfg)
        assert not results[plant].metrics["diverged"], results[plant].reason
    a, m = results["analytic"], results["mujoco"]
    damped = cfg.identification.actuated_damping or cfg.identification.passive_damping
    diff = float(np.max(np.abs(a.x[:, [0, 2]] - m.x[:, [0, 2]])))
    if damped:
        assert 1e-6 < diff < 0.2  # the damping the analytic model lacks shows, and stays small
    else:
        assert diff <= 1e-6
    ident = cfg.identification
    assert any(s == -1 for s in (ident.actuated_sign, ident.passive_sign)) or ident.force_per_ctrl != 1.0


def test_render_draws_any_systems_twin_and_checks_system(tmp_path):
    from nnsmc.cli import main

    out = tmp_path / "r"
    assert main(["run", "--system", "furuta", "--controller", "smc-sat", "--plant", "mujoco", "--duration", "0.5",
                 "--out", str(out)]) == 0
    assert main(["render", str(out), "--system", "crane", "--poster", str(tmp_path / "no.png")]) == 2
    assert not (tmp_path / "no.png").exists()
    poster = tmp_path / "p.png"
    assert main(["render", str(out), "--system", "furuta", "--poster", str(poster), "--width", "160",
                 "--height", "120"]) == 0
    from PIL import Image

    image = np.asarray(Image.open(poster).convert("RGB"), dtype=float)
    assert image.std() > 10  # a picture, not a blank frame


@pytest.mark.parametrize("name", sorted(systems.SYSTEMS))
def test_a_twin_missing_a_part_is_refused_in_one_line_naming_the_parts(name):
    """Every system writes its parameters into the parts of its twin it names; a twin without
    them (here every geom renamed) is refused with the list, not an AttributeError."""
    import mujoco

    from nnsmc.errors import ModelError

    S = systems.get(name)
    spec = mujoco.MjSpec.from_file(str(S.model_path))
    S.apply_params(spec, S.params_class())  # the shipped twin has every part
    spec = mujoco.MjSpec.from_file(str(S.model_path))
    for geom in spec.geoms:  # none of the geoms the system writes into is there any more
        if geom.name:
            geom.name = f"not_a_part_{geom.name}"
    with pytest.raises(ModelError, match=r"must have bodies '.+' and geoms '.+'") as err:
        S.apply_params(spec, S.params_class())
    assert "\n" not in str(err.value)


def test_a_parameter_record_takes_its_fields_from_its_declarations_only():
    from dataclasses import dataclass, fields

    from nnsmc.systems import crane
    from nnsmc.systems.base import DeclaredParams

    assert [f.name for f in fields(crane.Params)] == list(crane.PARAMS)
    assert all(f.default == crane.PARAMS[f.name].default for f in fields(crane.Params))
    with pytest.raises(TypeError, match="annotate none"):
        @dataclass(frozen=True)
        class Twice(DeclaredParams, declared=crane.PARAMS):
            M: float = 2.0
