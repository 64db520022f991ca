"""nnsmc's controllers on dm_control's own cartpole balance task (``nnsmc dmc``).

The must-show of issue 6: smc-sat, iansmc, lqr and stsmc each earn an episode
return >= 980 (of 1000) on seeds 0-4, with the parameters identified from the
suite's physics and no per-seed tuning.  About 0.3 s an episode here.
"""

from __future__ import annotations

import json

import pytest

from nnsmc.dmc import dmc_config, episode, load_env

MUST_SHOW = ("smc-sat", "iansmc", "lqr", "stsmc")
SEEDS = range(5)


@pytest.mark.parametrize("controller", MUST_SHOW)
def test_balance_return_at_least_980_on_every_seed(controller):
    returns = {}
    for seed in SEEDS:
        ep = episode(controller, seed)
        assert ep.steps == 1000
        returns[seed] = ep.episode_return
    assert min(returns.values()) >= 980.0, returns


def test_sign_smc_loses_reward_by_chattering():
    """The reward's small-control term penalises a law that switches every step."""
    ep = episode("smc", 0)
    assert ep.episode_return < 980.0
    assert ep.action_rms > 0.3


def test_controllers_get_the_identified_plant_and_force_limit():
    env = load_env(seed=0)
    try:
        from nnsmc.plants.identify import identify_model

        ident = identify_model(env.physics.model)
    finally:
        env.physics.free()
    cfg = dmc_config("stsmc", ident, 0.01, 10.0, {"C": "2"})
    assert cfg.nominal["M"].value == pytest.approx(1.0) and cfg.nominal["M"].source == "identified"
    assert cfg.nominal["l"].value == pytest.approx(0.5)
    assert cfg.gains["u_max"].value == 10.0 and cfg.gains["u_max"].source == "identified"
    assert cfg.gains["C"].value == 2.0 and cfg.gains["C"].source == "user"
    assert cfg.run["yd"].value == 0.0 and cfg.run["dt"].value == 0.01
    # The default surface is computed for the identified pole, not the paper's.
    assert cfg.gains["alpha2"].value == pytest.approx(-1.5 * ident.params.hinge_inertia / (0.1 * 0.5))


def test_same_seed_same_return():
    assert episode("lqr", 3).episode_return == episode("lqr", 3).episode_return


def test_cli_json_prints_the_return(run_module):
    proc = run_module("dmc", "--domain", "cartpole", "--task", "balance", "--controller", "lqr", "--seed", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["return"] >= 980.0 and out["seed"] == 1 and out["controller"] == "lqr"
    # No OpenGL is touched (no GLFW warning without a display) and nothing is left for exit-time destructors.
    assert "Exception ignored" not in proc.stderr and "GLFW" not in proc.stderr, proc.stderr


def test_cli_text_and_bad_input(run_cli, one_line_error):
    status, out, err = run_cli("dmc", "--controller", "stsmc", "--seed", "0")
    assert status == 0 and "return" in out
    one_line_error(*run_cli("dmc", "--controller", "nope"))
    one_line_error(*run_cli("dmc", "--controller", "lqr", "--task", "swingup"))
    one_line_error(*run_cli("dmc", "--controller", "lqr", "--set", "r=-1"))
