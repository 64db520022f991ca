"""The paper's controllers: convergence with the default design, failure with the
printed one, adaptation gradients, the Lyapunov function of eq. 30, plant agreement."""

from __future__ import annotations

import numpy as np
import pytest

from nnsmc import resolve, run
from nnsmc.controllers.rbf import basis_scalar
from nnsmc.runner import make_controller

CONTROLLERS = ("smc", "smc-sat", "iansmc", "nnsmc")


def _run(controller, plant="analytic", scenario="none", mass_scale=1.0, duration=20.0, **sets):
    cfg = resolve(plant=plant, controller=controller, scenario=scenario,
                  run_values={"mass_scale": mass_scale, "duration": duration}, sets=sets)
    return run(cfg)


@pytest.mark.parametrize("plant", ("analytic", "mujoco"))
@pytest.mark.parametrize("scenario", ("none", "matched", "unmatched"))
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_default_design_reaches_the_target(controller, scenario, plant):
    """|y - 2| <= 0.05 m over the last quarter of 20 s and |theta| <= 0.5 rad, both mass errors."""
    for mass_scale in (0.8, 1.2):
        res = _run(controller, plant, scenario, mass_scale)
        assert not res.diverged, res.reason
        late = res.t >= 15.0
        assert np.max(np.abs(res.x[late, 0] - 2.0)) <= 0.05
        assert np.max(np.abs(res.x[:, 2])) <= 0.5


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_printed_design_falls(controller):
    cfg = resolve(controller=controller, design="paper", run_values={"mass_scale": 1.2, "duration": 5.0})
    res = run(cfg)
    assert res.diverged and "theta" in res.reason
    assert res.metrics["t_fail"] < 2.0


def test_rbf_gradients_match_finite_differences():
    rng = np.random.default_rng(3)
    m = rng.uniform(-1, 1, 6)
    sigma = rng.uniform(0.3, 1.5, 6)
    h = 1e-6
    for s in rng.uniform(-2, 2, 5):
        phi, dm, ds = basis_scalar(s, m, sigma)
        for j in range(6):
            e = np.zeros(6)
            e[j] = h
            fd_m = (basis_scalar(s, m + e, sigma)[0][j] - basis_scalar(s, m - e, sigma)[0][j]) / (2 * h)
            fd_s = (basis_scalar(s, m, sigma + e)[0][j] - basis_scalar(s, m, sigma - e)[0][j]) / (2 * h)
            # Central differences: truncation O(h²) ~ 1e-12, round-off ~ 1e-16/h = 1e-10.
            assert abs(dm[j] - fd_m) < 1e-8
            assert abs(ds[j] - fd_s) < 1e-8
        # The activations are eq. 15's Gaussians.
        np.testing.assert_allclose(phi, np.exp(-(s - m) ** 2 / sigma**2), rtol=1e-14)


def test_lyapunov_function_decreases_outside_the_boundary_layer():
    """Nominal plant, no disturbance: Psi = 0, so W* = 0 and eq. 30 is V = S²/2 + |W|²/(2 eta1)."""
    res = _run("iansmc")
    S, W = res.column("S"), res.column("w_norm")
    eta1, phi = 1.0, 0.05
    V = 0.5 * S**2 + W**2 / (2 * eta1)
    outside = np.abs(S[:-1]) > phi
    assert outside.sum() > 1000
    # Continuous time gives dV/dt = -eta |S|; the zero-order hold adds O(dt²) per step (< 1e-9 here).
    assert np.max(np.diff(V)[outside]) <= 1e-9


def test_printed_adaptation_sign_breaks_the_lyapunov_decrease():
    res = _run("iansmc", duration=5.0, adapt_sign="printed")
    S, W = res.column("S"), res.column("w_norm")
    ok = np.isfinite(S) & np.isfinite(W)
    V = (0.5 * S**2 + W**2 / 2.0)[ok]
    assert np.max(np.diff(V)) > 1e-6


@pytest.mark.parametrize("controller", ("smc-sat", "iansmc", "nnsmc"))
def test_sat_variants_agree_on_both_plants(controller):
    a = _run(controller, "analytic", "matched", 1.2)
    m = _run(controller, "mujoco", "matched", 1.2)
    assert np.max(np.abs(a.x[:, 2] - m.x[:, 2])) <= 1e-5
    assert np.max(np.abs(a.x[:, 0] - m.x[:, 0])) <= 1e-5


def test_controllers_only_know_the_nominal_plant():
    cfg = resolve(controller="iansmc", run_values={"mass_scale": 1.2})
    ctrl = make_controller(cfg)
    assert ctrl.nominal.M == 20.0 and ctrl.nominal.m == 1.8
    assert cfg.true_params().M == pytest.approx(24.0)


def test_signals_are_columns_of_the_trajectory():
    res = _run("nnsmc", duration=1.0)
    assert res.columns[:6] == ("t", "y", "y_dot", "theta", "theta_dot", "u")
    assert {"S", "ueq", "ueq_nn", "w_norm"} <= set(res.columns)
    assert np.all(np.isfinite(res.column("ueq_nn")))
    assert res.column("w_norm")[-1] > 0  # the network has learnt something


def test_nn_output_tracks_the_true_equivalent_control():
    from nnsmc.report.runs import RunSpec, execute

    rec = execute(RunSpec("nnsmc", "analytic", "matched", 1.2), out_dir=None, duration=10.0)
    assert rec["ueq_nn_rel_err"] < 0.5
    assert rec["ueq_nn_rel_err"] < rec["ueq_nominal_rel_err"]  # it learnt more than the nominal model knows


def test_a_laws_parameters_are_filled_and_read_by_name():
    import numpy as np
    import pytest

    from nnsmc import kernels
    from nnsmc.config import resolve

    P = kernels.law_params(kernels.LAW_SMC, neg_eta=-2.0, phi=0.05, use_sign=False, u_max=np.inf)
    assert P[kernels.SMC_P.phi] == 0.05 and P[kernels.SMC_P.neg_eta] == -2.0
    with pytest.raises(ValueError, match="slots"):
        kernels.law_params(kernels.LAW_SMC, neg_eta=-2.0, phi=0.05, use_sign=False)  # u_max missing
    with pytest.raises(ValueError, match="slots"):
        kernels.law_params(kernels.LAW_SINE, amplitude=1.0, omega=2.0, phase=0.0)  # no such slot
    # every built-in controller's law_spec writes its law's slots, by name
    from nnsmc.runner import make_controller

    for name, kind in (("smc-sat", kernels.LAW_SMC), ("iansmc", kernels.LAW_IANSMC), ("nnsmc", kernels.LAW_NNSMC),
                       ("lqr", kernels.LAW_LQR), ("stsmc", kernels.LAW_STSMC), ("sine", kernels.LAW_SINE)):
        assert make_controller(resolve(controller=name)).law_spec()[0] == kind  # (law_params refuses a missing slot)
    ians = make_controller(resolve(controller="iansmc"))
    P = ians.law_spec()[1]
    assert (P[kernels.IANSMC_P.eta1], P[kernels.IANSMC_P.sigma_min]) == (ians.eta1, ians.sigma_min)
    smc = make_controller(resolve(controller="smc-sat"))
    assert smc.law_spec()[1][kernels.SMC_P.neg_eta] == -smc.eta and smc.law_spec()[1][kernels.SMC_P.phi] == smc.phi
