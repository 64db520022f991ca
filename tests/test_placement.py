"""Automatic surface design (nnsmc.placement): linearisation, eigenvalue placement, refusals."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from nnsmc.controllers import smc
from nnsmc.errors import InputError
from nnsmc.model import CartPoleParams, linearise, terms
from nnsmc.placement import (AUTO_RATIOS, FALLBACK_RATE, PARAMS, auto_design, auto_eigenvalues, linearise_numeric,
                             numerator_matrix, place_surface, surface_row, system_rate)
from nnsmc.surface import Surface, admissibility, zero_dynamics

PAPER = CartPoleParams()
DISTRIBUTED = CartPoleParams(M=5.0, m=2.0, L=0.8, J=0.03, l=0.35)


def cartpole_terms(p: CartPoleParams):
    """The cart-pole's (f1, f2, b1, b2) as the x1..x4 callable placement takes."""
    return lambda x1, x2, x3, x4: terms(p, x3, x4)


def random_cartpoles(n: int, seed: int) -> list[CartPoleParams]:
    """Cart-poles over two decades of mass and length; every other one a distributed pendulum (J > 0, l < L)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        M, m, L = 10 ** rng.uniform(-0.5, 1.7), 10 ** rng.uniform(-1.3, 1.0), 10 ** rng.uniform(-1.0, 0.3)
        if i % 2:
            l = L * rng.uniform(0.3, 1.0)
            out.append(CartPoleParams(M=M, m=m, L=L, J=m * l * l * rng.uniform(0.05, 2.0), l=l))
        else:
            out.append(CartPoleParams(M=M, m=m, L=L))
    return out


def random_eigenvalues(rng: np.random.Generator, rate: float) -> tuple[complex, complex, complex]:
    """Three distinct stable eigenvalues of modulus ~ rate: three reals or a real and a pair."""
    if rng.random() < 0.5:
        r = -rate * np.sort(rng.uniform(0.2, 3.0, 3))
        r[1] -= 0.2 * rate  # keep them apart: close roots are ill-conditioned
        r[2] -= 0.4 * rate
        return tuple(complex(v) for v in r)
    re, im = -rate * rng.uniform(0.1, 2.0), rate * rng.uniform(0.2, 2.0)
    return (complex(-rate * rng.uniform(0.2, 3.0)), complex(re, im), complex(re, -im))


def random_system(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random (A, B) of the x = (x1, x2, x3, x4) form: random rows 2 and 4 and b1, b2."""
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1] = rng.normal(0.0, 3.0, 4)
    A[3] = rng.normal(0.0, 10.0, 4)
    B = np.array([0.0, rng.normal(), 0.0, rng.normal()])
    return A, B


def zero_dynamics_from(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The 3 zero-dynamics eigenvalues of S = C x, by another route than nnsmc.surface (which
    restricts to an SVD basis of ker C): with the equivalent control u = -(C A x)/(C B) the
    state stays on S = 0, where x2 = -(C0 x1 + C2 x3 + C3 x4)/C1; in the coordinates
    z = (x1, x3, x4) the motion is z_dot = P A_cl N z."""
    A_cl = A - np.outer(B, C @ A) / (C @ B)
    N = np.array([[1.0, 0.0, 0.0], [-C[0] / C[1], -C[2] / C[1], -C[3] / C[1]], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    P = np.eye(4)[[0, 2, 3]]
    return np.linalg.eigvals(P @ A_cl @ N)


def matched_relative_error(got, want) -> float:
    """max_i |got_i - want_i| / |want_i| under the best pairing of the two sets of 3."""
    got, want = np.asarray(got, dtype=complex), np.asarray(want, dtype=complex)
    return min(float(np.max(np.abs(got[list(perm)] - want) / np.abs(want)))
               for perm in itertools.permutations(range(3)))


# --- 1. numerical linearisation -------------------------------------------------------------
def linearisation_error(p: CartPoleParams) -> tuple[float, float]:
    """(max over rows of |A_num - A| / max|A row|, max |B_num - B| / max|B|) against nnsmc.model.linearise."""
    A, B = linearise_numeric(cartpole_terms(p))
    A0, B0 = (np.array(v, dtype=float) for v in linearise(p))
    row = np.abs(A0).max(axis=1, keepdims=True)
    return float((np.abs(A - A0) / row).max()), float(np.abs(B - B0).max() / np.abs(B0).max())


@pytest.mark.parametrize("p", [PAPER, DISTRIBUTED], ids=["paper", "distributed"])
def test_numeric_linearisation_matches_the_closed_form(p):
    # The stated accuracy (placement.linearise_numeric): 1e-10 of each row's largest entry;
    # measured <= 3e-16 here.  B is evaluated, not differenced: exact to rounding.
    errA, errB = linearisation_error(p)
    assert errA <= 1e-10, errA
    assert errB <= 1e-15, errB


def test_numeric_linearisation_matches_on_random_cartpoles():
    # m/M from 0.003 to 30, J > 0 in half of them; measured worst 8e-14
    worst = max(linearisation_error(p)[0] for p in random_cartpoles(40, seed=11))
    assert worst <= 1e-10, worst


def test_numeric_linearisation_sees_every_coordinate_and_the_step():
    # A made-up system whose rows depend on all four states: the columns land in the right place.
    def t(x1, x2, x3, x4):
        return (2.0 * x1 - 3.0 * math.sin(x3) + x2 * x4, 5.0 * math.sin(x2) + 7.0 * x4 + x1**2, 1.5, -0.5 + x3)

    A, B = linearise_numeric(t, x_eq=(1.0, 0.0, 0.0, 0.0))
    want = np.array([[0, 1, 0, 0], [2, 0, -3, 0], [0, 0, 0, 1], [2, 5, 0, 7]], dtype=float)
    np.testing.assert_allclose(A, want, rtol=0, atol=1e-9)
    assert B.tolist() == [0.0, 1.5, 0.0, -0.5]
    A2, _ = linearise_numeric(t, x_eq=(1.0, 0.0, 0.0, 0.0), step=1e-2)  # a coarse step: error h⁴/30 · 5 ~ 2e-9
    np.testing.assert_allclose(A2, want, rtol=0, atol=1e-8)
    assert np.abs(A2 - want).max() > 1e-13  # ...but the step really was used
    with pytest.raises(InputError, match="step"):
        linearise_numeric(t, step=0.0)
    with pytest.raises(InputError, match="x_eq"):
        linearise_numeric(t, x_eq=(0.0, math.nan, 0.0, 0.0))
    with pytest.raises(InputError, match="finite"):
        linearise_numeric(lambda *x: (math.nan, 0.0, 1.0, 1.0))


# --- 2. placement -------------------------------------------------------------------------
def test_numerator_matrix_is_the_numerator_of_the_transfer_function():
    # C adj(sI - A) B = det(sI - A) · C (sI - A)^-1 B, checked at a few complex s.
    rng = np.random.default_rng(5)
    A, B = random_system(rng)
    C = rng.normal(size=4)
    coef = numerator_matrix(A, B) @ C
    for s in (0.3 + 1.1j, -2.0 + 0.5j, 4.0):
        want = np.linalg.det(s * np.eye(4) - A) * (C @ np.linalg.solve(s * np.eye(4) - A, B))
        assert abs(np.polyval(coef, s) - want) <= 1e-10 * abs(want), (s, np.polyval(coef, s), want)
    assert coef[0] == pytest.approx(C @ B, rel=1e-14)  # the s³ coefficient is C B = g_S


@pytest.mark.parametrize("eig", [(-2.0, -3.0 + 4.0j, -3.0 - 4.0j), (-1.0, -2.0, -5.0),
                                 (-2.5409, -2.7324 + 6.6369j, -2.7324 - 6.6369j), (-10.0, -0.5 + 0.1j, -0.5 - 0.1j)])
def test_placed_surface_has_the_requested_zero_dynamics_on_the_paper_cartpole(eig):
    A, B = (np.array(v, dtype=float) for v in linearise(PAPER))
    c1, c2, a1, a2 = place_surface(A, B, eig)
    s = Surface(c1, c2, a1, a2)
    assert matched_relative_error(zero_dynamics(s, PAPER), eig) <= 1e-8
    v = admissibility(s, PAPER)
    assert v["stable"] and v["gain_at_upright"] > 0, v
    assert a1 == -1.0  # |alpha1| = 1, and g_S > 0 with r > L_eq needs alpha1 < 0 (docs/design.md §2)


def test_placement_reproduces_todays_default_design():
    # Placing the default design's own eigenvalues gives the default design back (same normalisation alpha1 = -1).
    default = Surface(round(0.35 * smc.natural_rate(PAPER), 6), round(0.70 * smc.natural_rate(PAPER), 6),
                      -1.0, -smc.KAPPA * PAPER.equivalent_length)
    eig = zero_dynamics(default, PAPER)
    A, B = (np.array(v, dtype=float) for v in linearise(PAPER))
    got = np.array(place_surface(A, B, eig))
    np.testing.assert_allclose(got, [default.c1, default.c2, default.alpha1, default.alpha2], rtol=1e-10)


def test_placed_surfaces_on_random_cartpoles_including_distributed_pendulums():
    rng = np.random.default_rng(7)
    worst = 0.0
    for p in random_cartpoles(40, seed=12):
        A, B = (np.array(v, dtype=float) for v in linearise(p))
        eig = random_eigenvalues(rng, math.sqrt(A[3, 2]))
        s = Surface(*place_surface(A, B, eig))
        worst = max(worst, matched_relative_error(zero_dynamics(s, p), eig))
        assert admissibility(s, p)["gain_at_upright"] > 0
    assert worst <= 1e-8, worst


def test_placed_surfaces_on_random_controllable_systems():
    # Random rows 2 and 4 (upright or hanging passive coordinate, any coupling), checked by
    # an oracle that does not share code with nnsmc.surface or nnsmc.placement.
    rng = np.random.default_rng(8)
    worst, done = 0.0, 0
    while done < 200:
        A, B = random_system(rng)
        ctrb = np.column_stack([B, A @ B, A @ A @ B, A @ A @ A @ B])
        if np.linalg.cond(ctrb) > 1e8:  # nearly uncontrollable draws are for the refusal tests
            continue
        eig = random_eigenvalues(rng, float(np.max(np.abs(np.linalg.eigvals(A)))))
        c1, c2, a1, a2 = place_surface(A, B, eig)
        C = surface_row(c1, c2, a1, a2)
        assert abs(a1) == 1.0 and C @ B > 0
        worst = max(worst, matched_relative_error(zero_dynamics_from(A, B, C), eig))
        done += 1
    assert worst <= 1e-8, worst


# --- refusals -------------------------------------------------------------------------------
CART_A, CART_B = (np.array(v, dtype=float) for v in linearise(PAPER))


@pytest.mark.parametrize("eig,match", [
    ((1.0, -1.0, -2.0), "left half-plane"),
    ((0.0, -1.0, -2.0), "left half-plane"),
    ((-1.0, 0.5 + 2.0j, 0.5 - 2.0j), "left half-plane"),
    ((-1.0, -1.0 + 2.0j, -1.0 + 2.0j), "conjugate pair"),
    ((-1.0 + 1.0j, -2.0, -3.0), "conjugate pair"),
    ((-1.0, -2.0), "exactly 3"),
    ((-1.0, math.nan, -2.0), "finite"),
    (("a", -1.0, -2.0), "3 numbers"),
])
def test_requests_that_no_real_stable_surface_meets_are_refused(eig, match):
    with pytest.raises(InputError, match=match):
        place_surface(CART_A, CART_B, eig)


@pytest.mark.parametrize("case", ["passive row free of u and x", "passive row free of u", "u only on the passive row"])
def test_uncontrollable_systems_are_refused(case):
    A, B = CART_A.copy(), CART_B.copy()
    if case == "passive row free of u and x":  # B[3] = 0 and A[3, :] = 0: x3, x4 drift on their own
        A[3] = 0.0
        B[3] = 0.0
    elif case == "passive row free of u":  # a pendulum that neither the cart nor u moves
        A[1] = 0.0
        A[3] = [0.0, 0.0, 30.0, 0.0]
        B[3] = 0.0
    else:  # u drives only the passive row, and the actuated row ignores the passive one
        A[1] = 0.0
        B[1] = 0.0
    with pytest.raises(InputError, match="not controllable"):
        place_surface(A, B, (-1.0, -2.0, -3.0))


def surface_needing(rng: np.random.Generator, zero: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, eigenvalues) whose only placing surface has C[zero] = 0 (zero = 1: alpha1, 3: alpha2):
    draw C with that entry 0 until its zero dynamics are stable, and ask for them."""
    while True:
        A, B = random_system(rng)
        C = rng.normal(size=4)
        C[zero] = 0.0
        if C @ B == 0.0:
            continue
        eig = np.roots(numerator_matrix(A, B) @ C)
        if np.all(eig.real < 0) and np.min(np.abs(np.diff(np.sort_complex(eig)))) > 0.1:
            return A, B, eig


@pytest.mark.parametrize("zero,name", [(1, "alpha1"), (3, "alpha2")])
def test_placements_that_need_a_zero_weight_are_refused(zero, name):
    A, B, eig = surface_needing(np.random.default_rng(20 + zero), zero)
    with pytest.raises(InputError, match=f"{name} = 0"):
        place_surface(A, B, eig)
    # ...while a small step away from those eigenvalues is placed (the refusal is about the request, not A, B).
    c1, c2, a1, a2 = place_surface(A, B, eig * 1.1)
    assert abs(a1) == 1.0 and a2 != 0.0


def test_matrices_of_the_wrong_form_are_refused():
    A = CART_A.copy()
    A[0, 2] = 1.0
    with pytest.raises(InputError, match="rows 1 and 3"):
        place_surface(A, CART_B, (-1.0, -2.0, -3.0))
    with pytest.raises(InputError, match="B\\[0\\] and B\\[2\\]"):
        place_surface(CART_A, [1.0, 0.05, 0.0, -0.1], (-1.0, -2.0, -3.0))
    with pytest.raises(InputError, match="shape"):
        place_surface(CART_A[:3], CART_B, (-1.0, -2.0, -3.0))
    A[0, 2], A[1, 2] = 0.0, math.inf
    with pytest.raises(InputError, match="finite"):
        place_surface(A, CART_B, (-1.0, -2.0, -3.0))


# --- 3. default eigenvalues and the whole design -------------------------------------------
@pytest.mark.parametrize("p", [PAPER, DISTRIBUTED, *random_cartpoles(10, seed=14)])
def test_system_rate_of_a_cartpole_is_the_pendulums_rate_on_a_held_cart(p):
    # omega² = |A32 - (b2/b1) A12| = m l g / I = g / L_eq: today's natural_rate, whatever M is
    A, B = (np.array(v, dtype=float) for v in linearise(p))
    omega, how = system_rate(A, B)
    assert omega == pytest.approx(smc.natural_rate(p), rel=1e-12) and "held still" in how
    assert omega < math.sqrt(A[3, 2])  # not the free pendulum's rate (the cart recoils): a real choice


def test_system_rate_fallbacks():
    free = CART_A.copy()
    free[3, 2] = -25.0  # a crane-like hanging passive coordinate, ...
    free[1, 2] = 0.0  # ... that the actuated row does not see: both rates are 5 /s
    assert system_rate(free, CART_B)[0] == pytest.approx(5.0, rel=1e-15)
    locked = CART_A.copy()
    locked[3, 2] = CART_B[3] / CART_B[1] * locked[1, 2]  # no rate with the actuated coordinate held still
    omega, how = system_rate(locked, CART_B)
    assert omega == pytest.approx(math.sqrt(abs(locked[3, 2])), rel=1e-12) and "d f2/d x3" in how
    flat = CART_A.copy()
    flat[3, 2] = flat[1, 2] = 0.0
    flat[1, 0] = -16.0  # no passive stiffness at all: the actuated row's 4 /s
    omega, how = system_rate(flat, CART_B)
    assert omega == pytest.approx(4.0, rel=1e-12) and "eigenvalue" in how
    none = np.zeros((4, 4))
    none[0, 1] = none[2, 3] = 1.0
    assert system_rate(none, CART_B)[0] == FALLBACK_RATE
    np.testing.assert_allclose(auto_eigenvalues(free, CART_B), [-5.0 * r for r in AUTO_RATIOS], rtol=1e-15)


@pytest.mark.parametrize("p", [PAPER, DISTRIBUTED, *random_cartpoles(10, seed=13)])
def test_auto_design_on_cartpoles_is_admissible_with_positive_gain(p):
    d = auto_design(cartpole_terms(p))
    s = Surface(d["c1"], d["c2"], d["alpha1"], d["alpha2"])
    v = admissibility(s, p)
    assert v["stable"], v["reason"]
    assert v["gain_at_upright"] > 0 and d["gain_at_equilibrium"] == pytest.approx(v["gain_at_upright"], rel=1e-9)
    want = [complex(a, b) for a, b in d["eigenvalues"]]
    assert matched_relative_error(zero_dynamics(s, p), want) <= 1e-8  # d's A is numeric, zero_dynamics' analytic
    assert d["omega"] == pytest.approx(smc.natural_rate(p), rel=1e-9)
    # the singular angles found by scanning g_S are nnsmc.surface's closed-form ones
    np.testing.assert_allclose(sorted(d["singular_x3"]), v["singular_theta"], rtol=0, atol=1e-9)
    assert "omega" in d["reason"] and np.array(d["A"]).shape == (4, 4) and len(d["B"]) == 4


def test_auto_design_is_as_fast_as_todays_default_on_the_paper_cartpole():
    # docs/placement.md §4: the numbers of the comparison table.
    default = Surface(round(0.35 * smc.natural_rate(PAPER), 6), round(0.70 * smc.natural_rate(PAPER), 6),
                      -1.0, -smc.KAPPA * PAPER.equivalent_length)
    dv = admissibility(default, PAPER)
    d = auto_design(cartpole_terms(PAPER))
    av = admissibility(Surface(d["c1"], d["c2"], d["alpha1"], d["alpha2"]), PAPER)
    slow_default = max(re for re, _ in dv["eigenvalues"])
    slow_auto = max(re for re, _ in av["eigenvalues"])
    assert slow_default == pytest.approx(-2.5409, abs=1e-4) and slow_auto == pytest.approx(-2.5733, abs=1e-4)
    assert abs(slow_auto / slow_default - 1) < 0.02  # the slowest pole (settling) within 2 %
    assert av["gain_at_upright"] / dv["gain_at_upright"] == pytest.approx(1 / 1.9 / 0.5, rel=1e-9)  # +5.3 %
    assert av["singular_theta"][-1] == pytest.approx(math.acos(1 / (1 + 1 / 1.9)), rel=1e-9)  # 49.1 deg
    assert dv["singular_theta"][-1] == pytest.approx(math.acos(1 / 1.5), rel=1e-9)  # 48.2 deg
    # the pair is better damped than the default's 0.38
    re, im = min(av["eigenvalues"])
    assert -re / math.hypot(re, im) == pytest.approx(0.6 / math.hypot(0.6, 1.0), rel=1e-9)
    re, im = min(dv["eigenvalues"])
    assert -re / math.hypot(re, im) == pytest.approx(0.381, abs=1e-3)


def test_auto_design_has_the_same_geometry_on_every_cartpole():
    # With omega = sqrt(g/L_eq), S = 0's zero-dynamics polynomial (r - L_eq) s³ + ... + g s + g c1
    # (docs/design.md §2) fixes r = alpha2/alpha1 = L_eq (1 + 1/e2), e2 = 0.45·0.6·2 + 0.6² + 1 = 1.9:
    # the singular angle arccos(1/(1 + 1/e2)) does not depend on the masses or the inertia.
    for p in [PAPER, DISTRIBUTED, *random_cartpoles(20, seed=15)]:
        d = auto_design(cartpole_terms(p))
        assert d["alpha2"] / d["alpha1"] == pytest.approx(p.equivalent_length * (1 + 1 / 1.9), rel=1e-9)
        assert max(d["singular_x3"]) == pytest.approx(math.acos(1 / (1 + 1 / 1.9)), rel=1e-9)


def test_auto_design_takes_requested_eigenvalues_and_refuses_like_place_surface():
    d = auto_design(cartpole_terms(PAPER), eigenvalues=(-1.0, -2.0, -3.0))
    assert sorted(re for re, _ in d["eigenvalues"]) == [-3.0, -2.0, -1.0] and "as requested" in d["reason"]
    with pytest.raises(InputError, match="left half-plane"):
        auto_design(cartpole_terms(PAPER), eigenvalues=(-1.0, -2.0, 3.0))
    with pytest.raises(InputError, match="3 numbers"):
        auto_design(cartpole_terms(PAPER), eigenvalues=("a", -2.0, -3.0))
    with pytest.raises(InputError, match="not controllable"):
        auto_design(lambda x1, x2, x3, x4: (-x1, 0.0, 1.0, 0.0))
    assert "-omega (0.45, 0.6 +- 1j)" in auto_design(cartpole_terms(PAPER))["reason"]


def test_every_default_has_a_source_and_the_ratios_follow_them():
    assert all(decl.source in ("paper", "chosen") and decl.doc for decl in PARAMS.values())
    assert AUTO_RATIOS == (complex(PARAMS["slow"].default), complex(PARAMS["pair_re"].default, PARAMS["pair_im"].default),
                           complex(PARAMS["pair_re"].default, -PARAMS["pair_im"].default))


def sliding_closed_loop(p: CartPoleParams, d: dict, yd: float, x0, lam: float, n: int, dt: float = 1e-3) -> np.ndarray:
    """The nonlinear cart-pole (nnsmc.systems.derivative, RK4 at dt) under the exact equivalent control
    plus S_dot = -lam S, so that it slides on the placed surface: the rows of x for n steps.  The law
    is evaluated at every RK4 stage (a continuous-time feedback, not a zero-order hold, whose O(dt)
    delay would move the closed-loop eigenvalues by ~1e-3 relative)."""
    from nnsmc.systems import derivative

    C = surface_row(d["c1"], d["c2"], d["alpha1"], d["alpha2"])

    def rate(x):
        f1, f2, b1, b2 = terms(p, x[2], x[3])
        S = C @ (np.array(x) - [yd, 0.0, 0.0, 0.0])
        u = -(C[0] * x[1] + C[1] * f1 + C[2] * x[3] + C[3] * f2 + lam * S) / (C[1] * b1 + C[3] * b2)
        return derivative(p, x, u)

    x, out = tuple(x0), [tuple(x0)]
    for _ in range(n):
        k1 = rate(x)
        k2 = rate(tuple(x[i] + 0.5 * dt * k1[i] for i in range(4)))
        k3 = rate(tuple(x[i] + 0.5 * dt * k2[i] for i in range(4)))
        k4 = rate(tuple(x[i] + dt * k3[i] for i in range(4)))
        x = tuple(x[i] + dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(4))
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("p", [PAPER, DISTRIBUTED], ids=["paper", "distributed"])
def test_nonlinear_cartpole_sliding_on_the_auto_surface_decays_at_the_slow_pole(p):
    # A 0.5 m step from the paper's tilt (x0 = (-0.5, 0, 0.1, 0), yd = 0, so that e1 = x1 keeps its
    # relative precision down to 1e-14): once on S = 0 the error decays as exp(p_slow t), and the slope
    # of log|e1| over 10-13 s is the slow placed eigenvalue.  The pair (-0.6 omega against -0.45 omega)
    # is down to exp(-0.15 omega 10 s) there, which bounds the slope's relative error by
    # 2 exp(-0.15 omega 10 s) / (3 · 0.45 omega): 5e-5 (paper, omega = 5.72), 1.6e-4 (distributed,
    # omega = 5.00).  Measured: 3e-6 and 5e-5.
    d = auto_design(cartpole_terms(p))
    x = sliding_closed_loop(p, d, 0.0, (-0.5, 0.0, 0.1, 0.0), lam=10.0, n=13000)
    e1 = x[:, 0]
    slope = math.log(abs(e1[13000]) / abs(e1[10000])) / 3.0
    slow = max(re for re, _ in d["eigenvalues"])
    assert slope == pytest.approx(slow, rel=3e-4), (slope, slow)
    assert abs(e1[-1]) < 1e-12 and np.abs(x[:, 2]).max() < 0.5 * max(d["singular_x3"])
