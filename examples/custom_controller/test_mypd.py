"""Tests of the mypd plugin on both plants: ``pytest examples/custom_controller``.

Each run is a few simulated seconds of ``nnsmc.run`` (the runner steps a plain
Python controller in Python: well under a second a run).
"""

import numpy as np
import pytest

import nnsmc
import mypd  # noqa: F401  (registers "mypd"; pytest puts this folder on sys.path)

DURATION = 8.0  # s: S is near 0 within ~0.5 s, the cart then settles in ~5 s (clipped position error)


def run(plant: str, scenario: str = "none", mass_scale: float = 1.0, duration: float = DURATION) -> nnsmc.RunResult:
    """One run of mypd from the paper's start (0, 0, 0.1, 0) to yd = 2 m."""
    cfg = nnsmc.resolve(plant=plant, controller="mypd", scenario=scenario,
                        run_values={"mass_scale": mass_scale, "duration": duration})
    return nnsmc.run(cfg)


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
@pytest.mark.parametrize("mass_scale", [0.8, 1.2])
def test_stabilises_with_a_mass_error(plant, mass_scale):
    """True cart and bob masses 20 % off the nominal ones the controller knows."""
    res = run(plant, mass_scale=mass_scale)
    m = res.metrics
    assert not m["diverged"], m["reason"]
    assert m["y_err_final"] < 1e-3  # m (measured ~5e-5)
    assert m["theta_max"] < 0.25  # rad: far from the surface's singular angle (0.84 rad)
    assert m["settling_time_y"] is not None and m["settling_time_y"] < 6.0  # s (measured 4.9)
    assert abs(res.column("S")[-1]) < 1e-3  # on the surface S = 0 (measured ~5e-6)
    assert np.abs(res.x[-1, 1:]).max() < 1e-2  # at rest: y_dot, theta, theta_dot (measured < 1e-3)


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_matched_disturbance_leaves_a_bounded_offset(plant):
    """The paper's matched disturbance (d1 = 0.2 m/s², d2 = 0.7 sin(pi t / 12)) on a 20 % heavier plant."""
    # 12 s: y_err_late_max is taken over the second half, after the ~5 s approach
    m = run(plant, scenario="matched", mass_scale=1.2, duration=12.0).metrics
    assert not m["diverged"], m["reason"]
    assert m["y_err_late_max"] < 0.05  # m: nnsmc sweep's success criterion (measured ~0.035)
    assert m["theta_max"] < 0.25


def test_analytic_and_mujoco_agree():
    """The same controller on the analytic model (RK4) and on the MuJoCo twin (RK4), disturbed."""
    a = run("analytic", scenario="matched", mass_scale=1.2, duration=4.0)
    b = run("mujoco", scenario="matched", mass_scale=1.2, duration=4.0)
    assert a.data.shape == b.data.shape
    assert np.abs(a.x - b.x).max() < 1e-6  # m, m/s, rad, rad/s (measured ~1e-11; MuJoCo Euler: ~1e-2)
    assert np.abs(a.u - b.u).max() < 1e-3  # N, of forces up to 440 N (measured ~3e-9)
