"""nnsmc's twin as a dm_control Environment (nnsmc.dmc_env): steps, seeds, reward, disturbances."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import nnsmc
from nnsmc import dmc_env
from nnsmc.errors import InputError


@pytest.fixture
def make_env():
    made = []

    def _make(*args, **kwargs):
        env = dmc_env.load(*args, **kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.physics.free()  # STYLE: release MuJoCo's structures now


@pytest.mark.parametrize("scenario", dmc_env.SCENARIOS)
def test_environment_steps_with_finite_observations_and_bounded_reward(make_env, scenario):
    env = make_env(scenario, random=1)
    ts = env.reset()
    assert set(ts.observation) == {"position", "velocity"}
    assert ts.observation["position"].shape == (3,) and ts.observation["velocity"].shape == (2,)
    rng = np.random.default_rng(0)
    for _ in range(30):
        ts = env.step(rng.uniform(-20, 20, size=1))
        for v in ts.observation.values():
            assert np.all(np.isfinite(v))
        assert 0.0 <= ts.reward <= 1.0
    assert env.control_timestep() == pytest.approx(0.01) and env.physics.timestep() == 0.001
    spec = env.action_spec()
    assert spec.shape == (1,)


def test_same_seed_same_episode_other_seed_other_start(make_env):
    actions = np.random.default_rng(5).uniform(-30, 30, size=(50, 1))

    def episode(seed):
        env = make_env("matched", random=seed)
        obs = [np.concatenate(list(env.reset().observation.values()))]
        for a in actions:
            obs.append(np.concatenate(list(env.step(a).observation.values())))
        return np.array(obs)

    a, b, c = episode(7), episode(7), episode(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[0], c[0])


def test_physics_read_outs_and_named_elements(make_env):
    env = make_env("none", random=0)
    env.reset()
    p = env.physics
    q, v = p.data.qpos, p.data.qvel
    assert p.state() == (q[0], v[0], q[1], v[1])
    assert (p.cart_position(), p.pole_angle()) == (q[0], q[1])
    assert p.pole_angle_cosine() == pytest.approx(math.cos(q[1]))
    model = p.model.ptr
    for objtype, n in ((mujoco.mjtObj.mjOBJ_JOINT, model.njnt), (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
                       (mujoco.mjtObj.mjOBJ_BODY, model.nbody), (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)):
        assert all(mujoco.mj_id2name(model, objtype, i) for i in range(n)), objtype


@pytest.mark.parametrize("scenario", dmc_env.SCENARIOS)
def test_smc_sat_balances_it(make_env, scenario):
    """10 s at 10 ms (1000 steps), mass scale 1.2, the controller on the paper's nominal plant.
    The start is 2 m from yd, which caps the centred reward early on: measured returns 927 (none),
    928 (matched), 932 (unmatched) of 1000; doing nothing earns 29 before the pole falls."""
    env = make_env(scenario, mass_scale=1.2, random=0)
    res = dmc_env.run_controller(env, "smc-sat")
    assert res.steps == 1000 and not res.terminated
    assert res.episode_return >= 900
    assert abs(res.y_final - 2.0) < 0.05
    idle = dmc_env.run_controller(make_env(scenario, mass_scale=1.2, random=0), "none")
    assert idle.terminated and idle.episode_return < 100


@pytest.mark.parametrize("scen", ["none", "matched", "unmatched"])
def test_disturbances_match_the_mujoco_plant(make_env, scen):
    """One disturbance semantics (issue 12): the environment and nnsmc's MuJoCo plant share the compiled
    callback and its stage times, so the same closed loop (smc-sat at 1 ms, mass x1.2, exact paper
    start) follows ``nnsmc run``'s trajectory bit for bit, disturbed or not."""
    env = make_env(scen, mass_scale=1.2, control_timestep=0.001, spread=(0.0, 0.0), random=0)
    res = dmc_env.run_controller(env, "smc-sat")
    ref = nnsmc.run(nnsmc.resolve(plant="mujoco", controller="smc-sat", scenario=scen,
                                  run_values={"mass_scale": 1.2, "duration": 10}))
    assert np.array_equal(res.states, ref.x)


def test_refuses_a_control_step_that_is_not_a_multiple(make_env):
    with pytest.raises(InputError, match="control_timestep"):
        make_env("none", control_timestep=0.0015)
    with pytest.raises(InputError, match="unknown scenario"):
        make_env("windy")
