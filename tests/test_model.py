"""The analytic model (eq. 1-3, 14) against independent derivations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nnsmc.errors import InputError
from reference import rk4_step
from nnsmc.model import CartPoleParams, energy, linearise, mass_matrix, terms
from nnsmc.systems import derivative, euler_step
from nnsmc.plants.analytic import AnalyticPlant
from nnsmc.scenarios import PRESETS, Scenario, scenario

PAPER = CartPoleParams()
GENERAL = CartPoleParams(M=5.0, m=2.0, L=0.8, J=0.03, l=0.35)


def random_pendulum_states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-10.0, 10.0, n)])


def eq1_solve(p: CartPoleParams, theta: float, theta_dot: float) -> tuple[float, float, float, float]:
    """(f1, f2, b1, b2) by solving eq. 1 as a 2x2 linear system in (y_ddot, theta_ddot).

    Eq. 1 (point mass):  (m+M) y'' + m L cos(th) th'' = u + m L th'^2 sin(th)
                          cos(th) y'' + L th''         = g sin(th)
    For the general pendulum (Lagrange, centre of mass at l, inertia J about it) the
    second row is  m l cos(th) y'' + (J + m l^2) th'' = m g l sin(th); with J = 0 and
    l = L it is the point-mass row times m L.
    """
    s, c = math.sin(theta), math.cos(theta)
    lc = p.L if p.l is None else p.l
    if p.J == 0.0 and lc == p.L:
        A = np.array([[p.M + p.m, p.m * p.L * c], [c, p.L]])
        rhs_free = np.array([p.m * p.L * theta_dot**2 * s, p.g * s])
    else:
        A = np.array([[p.M + p.m, p.m * lc * c], [p.m * lc * c, p.J + p.m * lc**2]])
        rhs_free = np.array([p.m * lc * theta_dot**2 * s, p.m * p.g * lc * s])
    f = np.linalg.solve(A, rhs_free)              # u = 0
    b = np.linalg.solve(A, np.array([1.0, 0.0]))  # coefficient of u
    return float(f[0]), float(f[1]), float(b[0]), float(b[1])


def notes_closed_form(p: CartPoleParams, x3: float, x4: float) -> tuple[float, float, float, float]:
    """The corrected eq. 3 of docs/paper.md §2, typed in again here."""
    M, m, L, g = p.M, p.m, p.L, p.g
    D = M + m * math.sin(x3) ** 2
    f1 = (m * L * x4**2 * math.sin(x3) - m * g * math.sin(x3) * math.cos(x3)) / D
    f2 = ((M + m) * g * math.sin(x3) - m * L * x4**2 * math.sin(x3) * math.cos(x3)) / (L * D)
    return f1, f2, 1.0 / D, -math.cos(x3) / (L * D)


def term_scales(p: CartPoleParams, theta: float, theta_dot: float) -> np.ndarray:
    """Size of the parts summed in each of f1, f2, b1, b2.  f1 and f2 are differences
    that cancel to zero on a curve of states; there a 1e-12 relative error is only
    meaningful relative to the parts, not to their (tiny) difference."""
    s, c = abs(math.sin(theta)), abs(math.cos(theta))
    M, m, L, g = p.M, p.m, p.lc, p.g
    D = M + m * s * s
    cent = m * L * theta_dot**2 * s
    return np.array([(cent + m * g * s * c) / D, ((M + m) * g * s + cent * c) / (L * D), 1.0 / D, c / (L * D)])


@pytest.mark.parametrize("p", [PAPER, PAPER.scaled(0.8), CartPoleParams(M=3.0, m=1.0, L=1.2, g=9.0)],
                         ids=["paper", "mass x0.8", "other"])
def test_terms_match_eq1_solved_as_linear_system(p):
    # 1e-12 relative: both sides are a handful of float operations (solve of a well
    # conditioned 2x2 system); measured worst ~1e-13 over these states.
    for theta, theta_dot in random_pendulum_states(200, seed=1):
        got = np.array(terms(p, theta, theta_dot))
        ref = np.array(eq1_solve(p, theta, theta_dot))
        scale = np.maximum(np.abs(ref), term_scales(p, theta, theta_dot))
        err = np.abs(got - ref) / scale
        assert err.max() <= 1e-12, (theta, theta_dot, got, ref, err)


def test_terms_match_corrected_closed_forms_of_notes():
    # Same 1e-12 relative bound as above (closed forms vs the code's general formula).
    for theta, theta_dot in random_pendulum_states(200, seed=2):
        got = np.array(terms(PAPER, theta, theta_dot))
        ref = np.array(notes_closed_form(PAPER, theta, theta_dot))
        scale = np.maximum(np.abs(ref), term_scales(PAPER, theta, theta_dot))
        assert (np.abs(got - ref) / scale).max() <= 1e-12, (theta, theta_dot, got, ref)


def test_printed_eq3_typos_are_not_in_the_model():
    # The printed f1 has x4 (not x4²) and the printed f2 has cos x3 (not sin x3 cos x3):
    # at x3 = 2.5, x4 = 5 both printed forms differ from eq. 1 by more than 0.1.
    M, m, L, g = PAPER.M, PAPER.m, PAPER.L, PAPER.g
    x3, x4 = 2.5, 5.0
    D = M + m * math.sin(x3) ** 2
    printed_f1 = (m * L * x4 * math.sin(x3) - m * g * math.sin(x3) * math.cos(x3)) / D
    printed_f2 = ((M + m) * g * math.sin(x3) - m * L * x4**2 * math.cos(x3)) / (L * D)
    f1, f2, _, _ = terms(PAPER, x3, x4)
    assert abs(f1 - printed_f1) > 1e-1, (f1, printed_f1)
    assert abs(f2 - printed_f2) > 1e-1, (f2, printed_f2)


def test_general_pendulum_matches_its_own_lagrange_equations():
    # J > 0, l != L: the code's general formula against the Lagrange equations solved
    # numerically (1e-12 relative, as above).
    for theta, theta_dot in random_pendulum_states(100, seed=3):
        got = np.array(terms(GENERAL, theta, theta_dot))
        ref = np.array(eq1_solve(GENERAL, theta, theta_dot))
        scale = np.maximum(np.abs(ref), 1e-3 * np.abs(ref).max())
        assert (np.abs(got - ref) / scale).max() <= 1e-12, (theta, theta_dot, got, ref)


def test_general_pendulum_reduces_to_point_mass_when_J_is_0_and_l_is_L():
    explicit = CartPoleParams(J=0.0, l=PAPER.L)
    assert explicit.lc == PAPER.lc and explicit.hinge_inertia == PAPER.hinge_inertia
    for theta, theta_dot in random_pendulum_states(50, seed=4):
        # Exactly the same arithmetic, so exactly the same numbers.
        assert terms(explicit, theta, theta_dot) == terms(PAPER, theta, theta_dot)
    # ...and a distributed pendulum really is different (the test can tell them apart).
    assert terms(CartPoleParams(J=1e-3, l=PAPER.L), 1.0, 1.0) != terms(PAPER, 1.0, 1.0)


def test_mass_matrix_is_the_lhs_of_eq1():
    p = GENERAL
    th = 0.7
    M = np.array(mass_matrix(p, th))
    ref = np.array([[p.M + p.m, p.m * p.l * math.cos(th)], [p.m * p.l * math.cos(th), p.J + p.m * p.l**2]])
    np.testing.assert_allclose(M, ref, rtol=1e-15, atol=0)


def energy_by_hand(p: CartPoleParams, x) -> float:
    """Cart plus pendulum energy from the bob's (centre of mass) velocity."""
    y, yd, th, thd = x
    lc = p.lc
    vx = yd + lc * math.cos(th) * thd   # d/dt (y + l sin th)
    vz = -lc * math.sin(th) * thd       # d/dt (l cos th)
    return 0.5 * p.M * yd**2 + 0.5 * p.m * (vx**2 + vz**2) + 0.5 * p.J * thd**2 + p.m * p.g * lc * math.cos(th)


def test_energy_function_matches_bob_kinematics():
    rng = np.random.default_rng(5)
    for p in (PAPER, GENERAL):
        for x in rng.uniform(-3, 3, size=(20, 4)):
            assert energy(p, tuple(x)) == pytest.approx(energy_by_hand(p, x), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("p", [PAPER, GENERAL], ids=["point mass", "distributed"])
def test_rk4_conserves_energy_of_passive_undamped_system(p):
    """Free swing from (0, 0, 0.1, 0), u = 0, 20 s at dt = 1 ms.

    Measured here: max relative energy drift 4.6e-11 (point mass) and 6.9e-11
    (distributed pendulum); horizontal momentum drift 4e-10 kg m/s.  Euler drifts
    by 0.29 over the same run.  Bound: 1e-8 (RK4's error scales as dt^4; a
    first-order or a wrong integrator exceeds it by orders of magnitude).
    """
    dt, n = 1e-3, 20_000
    x = (0.0, 0.0, 0.1, 0.0)
    e0 = energy_by_hand(p, x)
    mom = lambda x: (p.M + p.m) * x[1] + p.m * p.lc * math.cos(x[2]) * x[3]  # noqa: E731
    p0 = mom(x)
    plant = AnalyticPlant(p, Scenario(), dt)
    plant.reset(x)
    drift = 0.0
    mom_drift = 0.0
    passed_bottom = False
    for _ in range(n):
        plant.step(0.0)
        x = plant.state()
        drift = max(drift, abs(energy_by_hand(p, x) - e0) / abs(e0))
        mom_drift = max(mom_drift, abs(mom(x) - p0))
        passed_bottom |= abs(math.cos(x[2]) + 1.0) < 1e-2
    assert passed_bottom, "the pendulum never swung through the bottom: the test would be trivial"
    assert drift < 1e-8, f"relative energy drift over 20 s: {drift:.3e}"
    assert mom_drift < 1e-7, f"horizontal momentum drift over 20 s: {mom_drift:.3e} kg m/s"

    # The same measurement separates Euler from RK4 (the test can fail).
    x = (0.0, 0.0, 0.1, 0.0)
    euler_drift = 0.0
    for k in range(n):
        x = euler_step(p, x, 0.0, k * dt, dt)
        euler_drift = max(euler_drift, abs(energy_by_hand(p, x) - e0) / abs(e0))
    assert euler_drift > 1e-3, f"Euler energy drift {euler_drift:.3e} unexpectedly small"


def test_power_balance_with_a_force():
    # dE/dt = u y_dot: over one RK4 step with u held, E1 - E0 equals the integral of
    # u y_dot, here by Simpson's rule on the step (error O(dt^5)); 1e-9 J absolute.
    p, dt, u = PAPER, 1e-3, 7.0
    x = (0.2, 0.5, 0.4, -1.0)
    x1 = rk4_step(p, x, u, 0.0, dt)
    xm = rk4_step(p, x, u, 0.0, dt / 2)
    work = u * dt / 6 * (x[1] + 4 * xm[1] + x1[1])
    assert energy(p, x1) - energy(p, x) == pytest.approx(work, abs=1e-9)
    assert abs(work) > 1e-3  # the force did real work


@pytest.mark.parametrize("p", [PAPER, GENERAL, CartPoleParams(M=2.0, m=1.0, L=1.0)],
                         ids=["paper", "distributed", "light cart"])
def test_linearise_matches_finite_difference_jacobian(p):
    # Central differences with h = 1e-6: truncation ~h² |f'''| ~ 1e-10 and rounding
    # ~eps |f| / h ~ 1e-9 for these magnitudes, so 1e-7 absolute is safe yet far
    # below the entries (smallest non-zero entry here ~0.3).
    A, B = linearise(p)
    A, B = np.array(A), np.array(B)
    h = 1e-6
    x0 = np.zeros(4)
    A_fd = np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A_fd[:, j] = (np.array(derivative(p, tuple(x0 + e), 0.0)) - np.array(derivative(p, tuple(x0 - e), 0.0))) / (2 * h)
    B_fd = (np.array(derivative(p, tuple(x0), h)) - np.array(derivative(p, tuple(x0), -h))) / (2 * h)
    np.testing.assert_allclose(A, A_fd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(B, B_fd, rtol=0, atol=1e-7)
    # Upright is unstable: A has a positive real eigenvalue sqrt(a_th) (sanity of the sign of g).
    assert np.linalg.eigvals(A).real.max() > 1.0


def test_derivative_adds_disturbance_accelerations():
    x = (0.3, -0.2, 0.5, 1.1)
    base = derivative(PAPER, x, 2.0)
    pert = derivative(PAPER, x, 2.0, 0.25, -0.75)
    assert pert[0] == base[0] and pert[2] == base[2]
    assert pert[1] - base[1] == pytest.approx(0.25, abs=1e-15)
    assert pert[3] - base[3] == pytest.approx(-0.75, abs=1e-15)


def test_scenario_accelerations_are_those_of_section_6():
    # d1 = 0.2, d2 = 0.7 sin(pi t / 12), dfu1 = 0.22 x1 cos x1, dfu2 = 1.2 x3 cos x2.
    t, (y, yd, th, thd) = 3.7, (1.3, -0.4, 0.2, 0.9)
    m = scenario("matched").accel(t, y, yd, th, thd)
    assert m == pytest.approx((0.2, 0.7 * math.sin(math.pi * t / 12)), rel=1e-15)
    u = scenario("unmatched").accel(t, y, yd, th, thd)
    assert u == pytest.approx((0.2 + 0.22 * y * math.cos(y), 0.7 * math.sin(math.pi * t / 12) + 1.2 * th * math.cos(yd)),
                              rel=1e-15)
    assert scenario("none").accel(t, y, yd, th, thd) == (0.0, 0.0)
    assert not scenario("none").active and scenario("matched").active
    assert set(PRESETS) == {"none", "matched", "unmatched"}
    with pytest.raises(InputError):
        scenario("bogus")
    with pytest.raises(InputError):
        Scenario(d1=math.nan)


BAD_POSITIVE = [0.0, -1.0, math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("name", ["M", "m", "L", "g"])
@pytest.mark.parametrize("value", BAD_POSITIVE, ids=["zero", "negative", "nan", "inf", "-inf"])
def test_params_reject_non_positive_or_non_finite(name, value):
    with pytest.raises(InputError, match=name):
        CartPoleParams(**{name: value})


@pytest.mark.parametrize("value", BAD_POSITIVE, ids=["zero", "negative", "nan", "inf", "-inf"])
def test_params_reject_bad_centre_of_mass_distance(value):
    with pytest.raises(InputError, match="l ="):
        CartPoleParams(l=value)


@pytest.mark.parametrize("value", [-1e-3, math.nan, math.inf])
def test_params_reject_bad_inertia(value):
    with pytest.raises(InputError, match="J"):
        CartPoleParams(J=value)


def test_params_accept_valid_values_and_input_error_is_a_value_error():
    p = CartPoleParams(M=1e-3, m=50.0, L=10.0, g=1.0, J=0.0, l=0.1)
    assert (p.M, p.m, p.L, p.lc) == (1e-3, 50.0, 10.0, 0.1)
    assert issubclass(InputError, ValueError)
    with pytest.raises(InputError):
        PAPER.scaled(0.0)
    s = PAPER.scaled(1.2)
    assert (s.M, s.m, s.L) == pytest.approx((24.0, 2.16, 0.3), rel=1e-15)
