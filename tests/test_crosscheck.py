"""Analytic model against the MuJoCo twin, trajectory by trajectory.

Measured here (dt = 1 ms, 5 s, RK4 on both): max |Δθ| 1.5e-10 rad (free fall),
1.2e-10 (sine), 1.1e-10 (sine, matched), 2.5e-10 (sine, unmatched), 4.5e-10
(free fall, unmatched, mass x1.2); max |Δy| ≤ 1.6e-11 m.  With Euler on either
side the differences are 0.46 to 20 rad.
"""

from __future__ import annotations

import pytest

from nnsmc.crosscheck import OPEN_LOOP_CASES, compare_case

CASES = {c.name: c for c in OPEN_LOOP_CASES}
# Both plants integrate eq. 14 with RK4 at 1 ms; they differ only in floating-point
# order and in the MJCF bob's 1e-12 kg m² inertia.  1e-6 leaves a 2000x margin over
# the measured 5e-10 and is still 100x below what a first-order integrator gives.
TOL = 1e-6


def test_open_loop_cases_are_the_ones_asked_for():
    free, sine = OPEN_LOOP_CASES[0], OPEN_LOOP_CASES[1]
    assert (free.controller, free.scenario, free.duration) == ("none", "none", 5.0)
    assert (sine.controller, sine.duration, dict(sine.sets)) == ("sine", 5.0, {"amplitude": 5.0, "omega": 2.0})
    assert {c.scenario for c in OPEN_LOOP_CASES} == {"none", "matched", "unmatched"}


@pytest.mark.parametrize("name", CASES)
def test_mujoco_matches_analytic_with_rk4(name):
    r = compare_case(CASES[name])
    assert r["diverged"] == {"analytic": False, "mujoco": False}
    assert r["max_abs_dtheta"] <= TOL, r
    assert r["max_abs_dy"] <= TOL, r
    assert r["max_abs_du"] <= TOL, r
    # Large motions (the pendulum falls from 0.1 rad and swings through the bottom),
    # so the agreement is not that of two plants sitting still.
    lo, hi = r["theta_range"]
    assert hi - lo > 3.0, r


@pytest.mark.parametrize("name", list(CASES)[:2])
@pytest.mark.parametrize("side", ["mujoco", "analytic"])
def test_euler_on_either_side_is_told_apart(name, side):
    # Euler is first order: differences of 0.46 rad (MuJoCo Euler) and 18-20 rad
    # (analytic Euler) after 5 s.  1e-4 shows the RK4 comparison above can fail.
    kwargs = {"mujoco_integrator": "euler"} if side == "mujoco" else {"analytic_integrator": "euler"}
    r = compare_case(CASES[name], **kwargs)
    assert r["max_abs_dtheta"] > 1e-4, r
