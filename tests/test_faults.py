"""Fault scenarios change the trajectory in the expected direction, on both plants;
with faults off nothing changes; runs are deterministic under a seed."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from nnsmc import resolve, run
from nnsmc.faults import Faults
from nnsmc.runner import make_controller, make_plant, simulate


def _run(plant="analytic", controller="smc-sat", duration=15.0, **sets):
    return run(resolve(plant=plant, controller=controller, run_values={"duration": duration}, sets=sets))


def test_faults_off_is_the_fault_free_path():
    cfg = resolve(controller="iansmc", scenario="matched", run_values={"duration": 3.0})
    kw = dict(dt=cfg.run["dt"].value, yd=2.0, theta_limit=cfg.run["theta_limit"].value)
    a = simulate(make_plant(cfg), make_controller(cfg), cfg.run["x0"].value, cfg.n_steps, **kw)
    b = simulate(make_plant(cfg), make_controller(cfg), cfg.run["x0"].value, cfg.n_steps, faults=Faults(),
                 rng=np.random.default_rng(5), **kw)
    assert a.columns == b.columns
    assert np.array_equal(a.data, b.data)


def test_sensor_noise_makes_the_force_rougher():
    clean, noisy = _run(), _run(noise_theta=0.002, noise_thetadot=0.02)
    assert noisy.metrics["chattering"] > 3 * clean.metrics["chattering"]
    assert "theta_meas" in noisy.columns
    # The controller saw the noise, the plant state is the true one.
    assert np.std(noisy.column("theta_meas")[-2000:] - noisy.column("theta")[-2000:]) == pytest.approx(0.002, rel=0.1)


def test_delay_shows_the_past_and_degrades_damping():
    base, late = _run(), _run(delay=0.03)
    k = 30  # 30 ms at 1 ms
    np.testing.assert_array_equal(late.column("theta_meas")[k:500], late.column("theta")[: 500 - k])
    assert late.metrics["iae_theta"] > base.metrics["iae_theta"]


def test_actuator_gain_loss_slows_the_cart():
    base, weak = _run(), _run(gain=0.4)
    np.testing.assert_allclose(weak.column("u"), 0.4 * weak.column("u_cmd"))
    assert weak.metrics["iae_y"] > base.metrics["iae_y"]


def test_force_limit_bounds_the_force_from_fault_time():
    base = _run()
    assert base.metrics["u_max"] > 70.0  # the free law needs more than the limits below
    lim = _run(force_limit=66.0, fault_time=0.3)
    assert not lim.diverged, lim.reason
    early = lim.t < 0.3
    np.testing.assert_array_equal(lim.u[early], lim.column("u_cmd")[early])  # before the fault: untouched
    assert np.max(np.abs(lim.u[~early])) <= 66.0
    assert lim.metrics["iae_y"] > base.metrics["iae_y"]
    assert _run(force_limit=62.0, fault_time=0.3).diverged  # too little authority: the pendulum falls


@pytest.mark.parametrize("plant", ("analytic", "mujoco"))
def test_push_on_the_cart_moves_it_forward(plant):
    base = _run(plant, duration=11.0)
    push = _run(plant, duration=11.0, push_force=60.0, push_time=10.0, push_duration=0.1)
    k = int(10.1 / 1e-3)  # end of the push: the cart has gained speed and ground in +x
    assert push.x[k, 1] - base.x[k, 1] > 0.01
    assert push.x[k, 0] - base.x[k, 0] > 0.001
    # Nothing before it (the state at t = 10.0 already holds the last RK4 stage of the step ending there).
    assert np.array_equal(push.x[: int(10.0 / 1e-3)], base.x[: int(10.0 / 1e-3)])


@pytest.mark.parametrize("plant", ("analytic", "mujoco"))
def test_push_on_the_bob_tilts_the_pendulum_forward(plant):
    base = _run(plant, duration=10.5)
    push = _run(plant, duration=10.5, push_force=10.0, push_time=10.0, push_duration=0.05, push_at="bob")
    k = int(10.05 / 1e-3)
    assert push.x[k, 2] - base.x[k, 2] > 1e-3  # bob pushed towards +x: theta grows (bob at y + L sin theta)


def test_pushes_are_the_same_on_both_plants():
    a = _run("analytic", duration=11.0, push_force=20.0, push_time=10.0, push_at="bob")
    m = _run("mujoco", duration=11.0, push_force=20.0, push_time=10.0, push_at="bob")
    assert np.max(np.abs(a.x[:, 2] - m.x[:, 2])) <= 1e-6


@pytest.mark.parametrize("plant", ("analytic", "mujoco"))
def test_a_large_disturbance_throws_the_pendulum_over_on_both_plants(plant):
    res = _run(plant, duration=12.0, push_force=400.0, push_time=10.0, push_duration=0.05, push_at="bob")
    assert res.diverged and "theta" in res.reason
    assert 10.0 < res.metrics["t_fail"] < 11.0


def test_fail_times_agree_across_plants():
    a = _run("analytic", duration=12.0, push_force=400.0, push_time=10.0, push_at="bob")
    m = _run("mujoco", duration=12.0, push_force=400.0, push_time=10.0, push_at="bob")
    assert a.metrics["t_fail"] == m.metrics["t_fail"]


def _cli(tmp, name, *args):
    out = tmp / name
    subprocess.run([sys.executable, "-m", "nnsmc", "run", "--controller", "smc-sat", "--duration", "2",
                    "--set", "noise_theta=0.001", "--out", str(out), *args], check=False, capture_output=True)
    return (out / "trajectory.csv").read_bytes(), (out / "metrics.json").read_bytes()


@pytest.mark.parametrize("plant", ("analytic", "mujoco"))
def test_same_seed_gives_identical_bytes_across_processes(tmp_path, plant):
    a = _cli(tmp_path, "a", "--seed", "7", "--plant", plant)
    b = _cli(tmp_path, "b", "--seed", "7", "--plant", plant)
    c = _cli(tmp_path, "c", "--seed", "8", "--plant", plant)
    assert a == b
    assert a[0] != c[0]
