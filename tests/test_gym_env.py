"""Gymnasium environments (nnsmc.gym): registration, the API checker, seeds, the same loop as
``nnsmc run``, rendering, bad options.

Episodes are short (1-2 s of simulated time at the 10 ms control step).  The rendering
checks are skipped only where no headless GL library exists (nnsmc.report.gl).
"""

from __future__ import annotations

import gc
import json
import math
import subprocess
import sys
import threading
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import nnsmc  # noqa: E402  (registers the ids)
from nnsmc import runner  # noqa: E402
from nnsmc.errors import InputError  # noqa: E402
from nnsmc.gym import ENVIRONMENTS  # noqa: E402
from nnsmc.gym.reward import balance_reward, force_reference  # noqa: E402
from nnsmc.report import gl  # noqa: E402

ENV_ID = "nnsmc/CartPendulum-v0"
PLANTS = ("analytic", "mujoco")
HAVE_GL = bool(gl.available_backends())
needs_gl = pytest.mark.skipif(not HAVE_GL, reason="no OpenGL library for headless rendering")
SMALL = dict(width=160, height=120)
# what check_env says of any Box in newtons and SI units: expected, not a defect
EXPECTED_WARNINGS = ("symmetric and normalized space", "minimum value is -infinity", "maximum value is infinity")


def make(**kw):
    return gymnasium.make(ENV_ID, **kw)


def rollout(env, actions, seed=None):
    """Observations (n+1, 4), rewards, the last step's flags and info, for a fixed action sequence."""
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    term = trunc = False
    info = {}
    for a in actions:
        obs, r, term, trunc, info = env.step(np.array([a]))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), term, trunc, info


def actions(n, scale=30.0):
    k = np.arange(n)
    return scale * np.sin(0.37 * k) + 5.0 * np.cos(1.3 * k)


def episode_threads():
    return [t for t in threading.enumerate() if t.name == "nnsmc-gym-episode"]


# --- registration ----------------------------------------------------------------
def test_every_row_of_the_table_is_registered_by_name():
    for row in ENVIRONMENTS:
        spec = gymnasium.spec(row.env_id)
        assert spec.entry_point == row.entry_point and isinstance(spec.entry_point, str)
        assert spec.max_episode_steps is None  # the environment truncates at its own duration
    assert ENV_ID in {row.env_id for row in ENVIRONMENTS}
    assert nnsmc.gym.register() == tuple(row.env_id for row in ENVIRONMENTS)  # twice: no second registration


def test_import_is_lazy_and_registers_in_either_order_or_without_gymnasium():
    """``import nnsmc`` never imports gymnasium (nor mujoco, nor the environment's module); the ids are
    there whether gymnasium is imported before or after nnsmc; without gymnasium nnsmc imports."""
    script = (
        "import json, sys\n"
        "order = sys.argv[1]\n"
        "if order == 'absent': sys.modules['gymnasium'] = None  # import gymnasium raises ImportError\n"
        "if order == 'before': import gymnasium\n"
        "import nnsmc\n"
        "out = {'gymnasium': sys.modules.get('gymnasium') is not None, 'mujoco': 'mujoco' in sys.modules}\n"
        "if order == 'after': import gymnasium\n"
        "out['registered'] = order != 'absent' and 'nnsmc/CartPendulum-v0' in gymnasium.registry\n"
        "out['env_module'] = 'nnsmc.gym.cartpendulum' in sys.modules\n"
        "print(json.dumps(out))\n"
    )
    seen = {order: json.loads(subprocess.run([sys.executable, "-c", script, order], capture_output=True, text=True,
                                             check=True, timeout=120).stdout)
            for order in ("before", "after", "absent")}
    assert seen["before"] == {"gymnasium": True, "mujoco": False, "registered": True, "env_module": False}
    assert seen["after"] == {"gymnasium": False, "mujoco": False, "registered": True, "env_module": False}
    assert seen["absent"] == {"gymnasium": False, "mujoco": False, "registered": False, "env_module": False}


# --- Gymnasium's own checker ---------------------------------------------------------
@pytest.mark.parametrize("env_id", [row.env_id for row in ENVIRONMENTS])
@pytest.mark.parametrize("plant", PLANTS)
def test_check_env_passes(env_id, plant):
    env = gymnasium.make(env_id, plant=plant, scenario="matched", duration=1.0, **SMALL)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, skip_render_check=True)  # rendered in a fresh process below
    finally:
        env.close()
    other = [str(w.message) for w in caught if not any(e in str(w.message) for e in EXPECTED_WARNINGS)]
    assert other == []


# --- seeds -------------------------------------------------------------------------
def test_default_reset_is_nnsmc_runs_start_for_every_seed():
    env = make()
    x0 = nnsmc.resolve().run["x0"].value
    for seed in (None, 0, 7):
        obs, info = env.reset(seed=seed)
        assert obs.tolist() == list(x0) == info["state"].tolist()
    env.close()


@pytest.mark.parametrize("plant", PLANTS)
def test_same_seed_same_bits_other_seed_differs(plant):
    kw = dict(plant=plant, scenario="matched", duration=1.0, x0_spread=(0.05, 0.0, 0.02, 0.0), noise_theta=0.002,
              terminate_on_fall=False)
    env = make(**kw)
    a = actions(100)
    first = rollout(env, a, seed=3)
    again = rollout(env, a, seed=3)
    other = rollout(env, a, seed=4)
    env.close()
    fresh = make(**kw)
    from_fresh = rollout(fresh, a, seed=3)
    fresh.close()
    for run in (again, from_fresh):
        assert np.array_equal(first[0], run[0]) and np.array_equal(first[1], run[1])
    assert len(first[0]) == 101 and first[3]  # ran to the truncation at 1 s
    assert not np.array_equal(first[0][0], other[0][0])  # reset randomised the start
    assert np.all(np.abs(first[0][0] - (0.0, 0.0, 0.1, 0.0)) <= (0.05, 0.0, 0.02 + 3e-2, 0.0))


# --- the same loop as nnsmc run ----------------------------------------------------
@pytest.mark.parametrize("plant", PLANTS)
def test_fixed_actions_follow_simulate_bit_for_bit(plant, recorder):
    """A rollout equals ``runner.simulate`` on the same config with the same forces: every row,
    including sensor noise (the episode's generator) and an actuator fault."""
    kw = dict(plant=plant, scenario="matched", mass_scale=1.2, duration=1.0, noise_y=0.001, gain=0.8,
              fault_time=0.5, terminate_on_fall=False)
    env = make(**kw)
    a = actions(100)
    obs, rewards, term, trunc, _ = rollout(env, a, seed=11)
    assert trunc and not term
    got = env.unwrapped.last_result
    cfg = env.unwrapped.config
    env.close()
    assert cfg.plant == plant and cfg.run["mass_scale"].value == 1.2 and cfg.control_every == 10
    replay = recorder(force=lambda k, t, x: a[min(k, len(a) - 1)], stabilising=False)
    want = runner.simulate(runner.make_plant(cfg), replay, cfg.run["x0"].value, cfg.n_steps, dt=cfg.run["dt"].value,
                           yd=cfg.run["yd"].value, theta_limit=cfg.run["theta_limit"].value, rail=cfg.run["rail"].value,
                           control_every=cfg.control_every, faults=cfg.faults_obj(), rng=np.random.default_rng(11))
    assert got.columns == want.columns and "u_cmd" in got.columns and "y_meas" in got.columns
    assert np.array_equal(got.data, want.data, equal_nan=True)
    # the observations are the measurements at the control instants, the rewards those of the true rows
    rows = want.data[::10]
    meas = [want.columns.index(c) for c in ("y_meas", "y_dot_meas", "theta_meas", "theta_dot_meas")]
    assert np.array_equal(obs, rows[:, meas])
    u_cmd = want.data[::10, want.columns.index("u_cmd")][:-1]
    ref = force_reference(*(cfg.true_params().as_dict()[k] for k in ("M", "m", "g")))
    expected = [balance_reward(r[1], r[3], u, 2.0, ref) for r, u in zip(rows[1:], u_cmd)]
    assert rewards.tolist() == expected


@pytest.mark.parametrize("plant", PLANTS)
def test_an_nnsmc_controller_as_the_agent_is_nnsmc_run(plant):
    """nnsmc's SMC, built as ``nnsmc run`` builds it, driving the environment, gives ``nnsmc.run``'s trajectory."""
    common = dict(plant=plant, scenario="unmatched")
    values = dict(mass_scale=0.8, duration=1.0, control_period=0.002)
    env = make(**common, **values, action_limit=1e6)
    cfg = nnsmc.resolve(controller="smc", **common, run_values=values)
    ctrl = runner.make_controller(cfg)
    ctrl.reset()
    obs, info = env.reset()
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(np.array([ctrl(info["t"], tuple(obs))]))
        done = term or trunc
    got = env.unwrapped.last_result
    env.close()
    want = nnsmc.run(cfg)
    assert trunc and not want.diverged
    # every state and applied force; the last row's force is never applied (nnsmc run computes it,
    # the environment holds the last action there); the SMC's own signals are not the agent's
    assert np.array_equal(got.data[:, :5], want.data[:, :5])
    assert np.array_equal(got.data[:-1, 5], want.data[:-1, 5])


# --- episodes: the end, the limits, the threads ------------------------------------------
def test_a_fall_terminates_with_its_reason_then_step_refuses():
    env = make(duration=5.0)
    obs, rewards, term, trunc, info = rollout(env, np.zeros(500))
    assert term and not trunc
    assert "theta_limit" in info["reason"] and abs(obs[-1][2]) > math.pi / 2
    assert env.unwrapped.last_result.reason == info["reason"]
    assert np.all((rewards >= 0) & (rewards <= 1)) and rewards[-1] < rewards[0]
    with pytest.raises(InputError, match="call reset"):
        env.step(np.array([0.0]))
    env.close()


def test_actions_are_clipped_to_the_box_and_terminate_on_fall_can_be_off():
    env = make(duration=0.5, terminate_on_fall=False, action_limit=5.0)
    assert env.action_space.high.tolist() == [5.0]
    _, _, term, trunc, _ = rollout(env, np.full(50, 1e3))
    assert trunc and not term
    u = env.unwrapped.last_result.u
    assert np.all(u == 5.0) and env.unwrapped.clipped_steps == 50
    default = make()
    p = nnsmc.resolve().nominal_params()
    assert default.action_space.high.tolist() == [(p.M + p.m) * p.g]
    assert default.unwrapped.as_json()["environment"]["action_limit"] == {"value": (p.M + p.m) * p.g,
                                                                          "source": "chosen"}
    env.close()
    default.close()


def test_reset_option_x0_and_abandoned_episodes_end_their_threads():
    env = make()
    obs, _ = env.reset(options={"x0": (0.5, 0.0, -0.05, 0.0)})
    assert obs.tolist() == [0.5, 0.0, -0.05, 0.0]
    env.step(np.array([1.0]))
    env.reset()  # mid-episode: the old loop ends
    assert len(episode_threads()) == 1
    with pytest.raises(InputError, match="unknown reset option"):
        env.reset(options={"x1": 0})
    env.close()
    dropped = make()
    dropped.reset()
    del dropped
    gc.collect()
    assert episode_threads() == []


# --- rendering ----------------------------------------------------------------------
RENDER_SCRIPT = """
import json, sys, warnings
import numpy as np
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import nnsmc

out = {}
for plant in ("analytic", "mujoco"):
    env = gym.make("nnsmc/CartPendulum-v0", plant=plant, render_mode="rgb_array", width=160, height=120,
                   duration=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped)  # with its render checks, for every declared render mode
    env.reset()
    first = env.render()
    for _ in range(30):
        env.step(np.array([150.0]))
    moved = env.render()
    env.close()
    plain = gym.make("nnsmc/CartPendulum-v0", plant=plant)
    plain.reset()
    out[plant] = {"shape": list(first.shape), "dtype": str(first.dtype), "std": float(first.std()),
                  "colours": len(np.unique(first.reshape(-1, 3), axis=0)),
                  "moved": bool(not np.array_equal(first, moved)), "plain": plain.render() is None}
    plain.close()
print(json.dumps(out))
"""


@needs_gl
def test_rgb_array_frames_are_the_videos_and_not_blank():
    """In a fresh process, where the environment chooses the GL backend before mujoco is imported
    (here another test may have imported mujoco without ``MUJOCO_GL``)."""
    done = subprocess.run([sys.executable, "-c", RENDER_SCRIPT], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Exception ignored" not in done.stderr  # every GL context closed
    for plant, seen in json.loads(done.stdout).items():
        assert seen["shape"] == [120, 160, 3] and seen["dtype"] == "uint8", plant
        assert seen["std"] > 10 and seen["colours"] > 20, plant  # not blank
        assert seen["moved"] and seen["plain"], plant


# --- bad input ------------------------------------------------------------------------
@pytest.mark.parametrize("kw, message", [
    (dict(scenario="windy"), "unknown scenario 'windy'"),
    (dict(mass_scale=-1.0), "mass_scale = -1.0 is not allowed"),
    (dict(plant="rigid"), "unknown plant 'rigid'"),
    (dict(masss_scale=1.2), "unknown option(s) masss_scale"),
    (dict(x0_spread=(0.1, -1, 0, 0)), "x0_spread"),
    (dict(action_limit=0), "action_limit = 0.0 is not allowed"),
    (dict(duration=1.005), "not an integer multiple of control_period"),
    (dict(render_mode="ansi"), "render_mode = 'ansi'"),
    (dict(width=15), "width = 15 is not allowed"),
    (dict(hinge_damping=0.1), "need the MuJoCo plant"),
])
@pytest.mark.filterwarnings("ignore:.*not in the possible render_modes")  # gymnasium's, before ours
def test_bad_options_raise_one_line(kw, message):
    with pytest.raises(InputError) as info:
        make(**kw)
    text = str(info.value)
    assert message in text and "\n" not in text
    assert isinstance(info.value, ValueError)


# --- the reward is dm_control's cartpole reward, which dmc_env's task also uses ---------
def test_reward_is_dm_controls_tolerance_reward():
    pytest.importorskip("dm_control")
    from dm_control.utils import rewards

    from nnsmc.dmc_env import CartPoleTask

    def reference(y, th, u, yd, u_ref):  # dm_control's cartpole reward, as rewards.tolerance defines it
        upright = (1.0 + math.cos(th)) / 2.0
        centred = (1.0 + float(rewards.tolerance(y - yd, margin=2.0))) / 2.0
        small = float(rewards.tolerance(u / u_ref, margin=1.0, value_at_margin=0.0, sigmoid="quadratic"))
        return upright * centred * (4.0 + small) / 5.0

    class Physics:  # the read-outs CartPoleTask.get_reward uses
        def __init__(self, y, th, u):
            self.y, self.th, self.u = y, th, u

        def cart_position(self):
            return self.y

        def pole_angle(self):
            return self.th

        def force(self):
            return self.u

    task = CartPoleTask("none", yd=2.0, u_ref=42.8)
    rng = np.random.default_rng(0)
    for y, th, u in [(2.0, 0.0, 0.0), (0.0, 0.1, 0.0), (-3.0, 2.5, 50.0), *rng.normal(0, [2, 1, 40], (50, 3))]:
        assert balance_reward(y, th, u, 2.0, 42.8) == pytest.approx(reference(y, th, u, 2.0, 42.8), rel=1e-12,
                                                                     abs=1e-15)
        assert task.get_reward(Physics(y, th, u)) == balance_reward(y, th, u, 2.0, 42.8)  # one implementation
    assert force_reference(20.0, 1.8, 9.81) == pytest.approx(42.8, abs=0.05)


def test_a_config_files_plant_and_scenario_apply_unless_given(tmp_path):
    from nnsmc.gym.cartpendulum import CartPendulumEnv

    path = tmp_path / "env.toml"
    path.write_text('plant = "mujoco"\nscenario = "matched"\n')
    env = CartPendulumEnv(config_file=str(path))
    assert (env.config.plant, env.config.scenario) == ("mujoco", "matched")
    env.close()
    env = CartPendulumEnv(plant="analytic", config_file=str(path))
    assert (env.config.plant, env.config.scenario) == ("analytic", "matched")
    env.close()
    assert CartPendulumEnv().config.plant == "analytic"


def test_the_wide_camera_of_finished_runs_is_refused():
    from nnsmc.gym.cartpendulum import CartPendulumEnv

    with pytest.raises(InputError, match="wide"):
        CartPendulumEnv(render_mode="rgb_array", camera="wide")
