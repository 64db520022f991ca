"""Baselines beyond the paper: LQR on the nominal linearisation and super-twisting SMC.

Both meet the convergence criterion the paper's controllers meet
(tests/test_controllers.py), the LQR gain and cost agree with the Riccati
equation, and the super-twisting law does not chatter where sign-SMC does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from nnsmc import resolve, run
from nnsmc.controllers.limits import ForceLimit
from nnsmc.model import CartPoleParams
from nnsmc.systems import derivative
from nnsmc.plants.analytic import AnalyticPlant
from nnsmc.runner import make_controller, simulate

BASELINES = ("lqr", "stsmc")


def _run(controller, plant="analytic", scenario="none", mass_scale=1.0, duration=20.0, x0=None, **run_values):
    cfg = resolve(plant=plant, controller=controller, scenario=scenario, x0=x0,
                  run_values={"mass_scale": mass_scale, "duration": duration, **run_values})
    return cfg, run(cfg)


@pytest.mark.parametrize("plant", ("analytic", "mujoco"))
@pytest.mark.parametrize("scenario", ("none", "matched", "unmatched"))
@pytest.mark.parametrize("controller", BASELINES)
def test_default_design_reaches_the_target(controller, scenario, plant):
    """The criterion of tests/test_controllers.py: |y - 2| <= 0.05 m over the last quarter of
    20 s and |theta| <= 0.5 rad, at mass scale 0.8 and 1.2."""
    for mass_scale in (0.8, 1.2):
        _, res = _run(controller, plant, scenario, mass_scale)
        assert not res.diverged, res.reason
        late = res.t >= 15.0
        assert np.max(np.abs(res.x[late, 0] - 2.0)) <= 0.05
        assert np.max(np.abs(res.x[:, 2])) <= 0.5


def _numerical_linearisation(p: CartPoleParams) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of eq. 2 at upright, independent of nnsmc.model.linearise."""
    h = 1e-6
    A = np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A[:, j] = (np.array(derivative(p, tuple(e), 0.0)) - np.array(derivative(p, tuple(-e), 0.0))) / (2 * h)
    B = (np.array(derivative(p, (0.0,) * 4, h)) - np.array(derivative(p, (0.0,) * 4, -h))) / (2 * h)
    return A, B.reshape(4, 1)


@pytest.mark.parametrize("nominal", [CartPoleParams(), CartPoleParams(M=1.0, m=0.1, L=0.689, J=0.00942, l=0.5)],
                         ids=["paper", "dm_control"])
def test_lqr_gain_is_scipys_and_the_closed_loop_is_hurwitz(nominal):
    sets = {k: repr(v) for k, v in nominal.as_dict().items()}
    cfg = resolve(controller="lqr", sets=sets)
    ctrl = make_controller(cfg)
    A, B = _numerical_linearisation(nominal)
    Q = np.diag([ctrl.q[0], ctrl.q[1], ctrl.q[2], ctrl.q[3]])
    R = np.array([[ctrl.r]])
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P).ravel()
    # Finite differences carry ~1e-10 relative error into A and B; the CARE is well conditioned here.
    np.testing.assert_allclose(ctrl.K, K, rtol=1e-6)
    eig = np.linalg.eigvals(A - B @ K.reshape(1, 4))
    assert np.all(eig.real < 0), eig
    np.testing.assert_allclose(np.linalg.eigvals(ctrl.closed_loop()), eig, rtol=1e-6)


def test_lqr_cost_matches_half_x0_P_x0():
    """dm_control's lqr_test idea: from a small state, the simulated cost ½∫(eᵀQe + r u²)dt
    equals ½ x0ᵀ P x0.  The zero-order hold at dt and the left Riemann sum are first order
    in dt (measured 3.9e-4 at dt = 2^-10 s, 2.1e-4 at 2^-11); the nonlinearity is O(θ²) ~ 1e-4.
    Tolerance 2e-3; 20 s leaves e^(-20·1.9) of the cost unaccounted."""
    x0 = (0.01, 0.0, 0.01, 0.0)
    cfg, res = _run("lqr", x0=",".join(map(str, x0)), yd=0.0, dt=2.0**-10)
    assert not res.diverged
    P = make_controller(cfg).P
    expected = 0.5 * np.array(x0) @ P @ np.array(x0)
    assert res.column("lqr_cost")[-1] == pytest.approx(expected, rel=2e-3)


def test_stsmc_chatters_far_less_than_sign_smc():
    """Chattering index (total variation of u per second): super-twisting moves the
    discontinuity into the integrator, so u is continuous; sign-SMC switches every step."""
    _, smc = _run("smc", scenario="matched", mass_scale=1.2, duration=10.0)
    _, st = _run("stsmc", scenario="matched", mass_scale=1.2, duration=10.0)
    assert not smc.diverged and not st.diverged
    # Measured (10 s): smc 1.1e5 N/s, stsmc 85 N/s (smc-sat 62 N/s, mostly the reaching transient).
    assert st.metrics["chattering"] < smc.metrics["chattering"] / 100


def test_stsmc_holds_the_surface_to_second_order():
    """On the sliding phase S and dS/dt go to zero: |S| over the last quarter is orders of
    magnitude below smc-sat's boundary-layer residual."""
    _, st = _run("stsmc", scenario="matched", mass_scale=1.2)
    _, sat = _run("smc-sat", scenario="matched", mass_scale=1.2)
    late = st.t >= 15.0
    assert np.max(np.abs(st.column("S")[late])) < 1e-4
    assert np.max(np.abs(st.column("S")[late])) < np.max(np.abs(sat.column("S")[late])) / 100


def test_stsmc_gains_follow_from_C_unless_set():
    ctrl = make_controller(resolve(controller="stsmc", sets={"C": "4"}))
    assert (ctrl.k1, ctrl.k2) == (pytest.approx(3.0), pytest.approx(4.4))
    ctrl = make_controller(resolve(controller="stsmc", sets={"C": "4", "k1": "2", "k2": "5"}))
    assert (ctrl.k1, ctrl.k2) == (2.0, 5.0)


@pytest.mark.parametrize("controller", ("lqr", "stsmc", "smc-sat", "iansmc"))
def test_force_limit_clips_and_counts(controller):
    cfg = resolve(controller=controller, run_values={"duration": 2.0}, sets={"u_max": "15"})
    ctrl = make_controller(cfg)
    plant = AnalyticPlant(cfg.true_params(), cfg.scenario_obj(), cfg.run["dt"].value)
    res = simulate(plant, ctrl, cfg.run["x0"].value, cfg.n_steps, dt=cfg.run["dt"].value, yd=2.0)
    assert np.max(np.abs(res.u)) <= 15.0
    assert ctrl.limit.clipped > 0  # a 2 m step needs more than 15 N at first


def test_force_limit_passes_nan_and_none():
    lim = ForceLimit(None)
    assert lim(1e9) == 1e9 and lim.clipped == 0
    lim = ForceLimit(10.0)
    assert lim(-30.0) == -10.0 and lim(3.0) == 3.0 and lim.clipped == 1 and lim.fraction == 0.5
    assert math.isnan(lim(math.nan))  # the runner must still see a non-finite force
