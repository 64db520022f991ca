"""Sliding-surface admissibility: the zero dynamics on S = 0 and singular angles."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nnsmc.cli import main
from nnsmc.controllers.base import Controller
from nnsmc.model import CartPoleParams, terms
from nnsmc.plants.analytic import AnalyticPlant
from nnsmc.runner import simulate
from nnsmc.scenarios import Scenario
from nnsmc.surface import Surface, admissibility, gain_sign_change_angles

PAPER = CartPoleParams()


def polynomial_roots(s: Surface, p: CartPoleParams) -> np.ndarray:
    """Roots of (r - L) s³ + (r c2 - L c1) s² + g s + g c1 (docs/design.md), point mass only."""
    r = s.alpha2 / s.alpha1
    return np.roots([r - p.L, r * s.c2 - p.L * s.c1, p.g, p.g * s.c1])


@pytest.mark.parametrize("c1,c2", [(0.5, 0.5), (1, 1), (1, 5), (3, 1), (10, 20), (0.1, 50)])
def test_printed_surface_is_unstable_for_any_positive_c(c1, c2):
    s = Surface(c1, c2, 2 / PAPER.L**2, 1.0)
    v = admissibility(s, PAPER)
    assert not v["stable"]
    assert max(re for re, _ in v["eigenvalues"]) > 0


@pytest.mark.parametrize("r,c1,c2", [(0.45, 2, 4), (0.6, 1, 3), (0.9, 0.5, 1.0), (0.2, 1, 2), (0.6, 3, 1)])
def test_numeric_zero_dynamics_match_the_derived_polynomial(r, c1, c2):
    s = Surface(c1, c2, -1.0, -r)
    got = np.sort_complex(np.array([complex(a, b) for a, b in admissibility(s, PAPER)["eigenvalues"]]))
    want = np.sort_complex(polynomial_roots(s, PAPER))
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8)
    # Stable iff r > L and c2 > c1 > 0 (Routh-Hurwitz on the cubic).
    assert admissibility(s, PAPER)["stable"] == (r > PAPER.L and c2 > c1 > 0)


@pytest.mark.parametrize("params", [PAPER, CartPoleParams(M=5, m=0.5, L=0.6), CartPoleParams(J=0.004, l=0.25, L=0.5)])
def test_default_design_is_admissible_on_other_plants(params):
    from nnsmc.config import resolve

    sets = {k: v for k, v in params.as_dict().items() if k != "l"} | {"l": params.lc}
    g = resolve(controller="smc", sets=sets).controller_params()
    v = admissibility(Surface(g["c1"], g["c2"], g["alpha1"], g["alpha2"]), params)
    assert v["stable"], v["reason"]


def test_singular_angles_are_where_the_gain_vanishes():
    s = Surface(2, 4, -1.0, -0.45)
    angles = gain_sign_change_angles(s, PAPER)
    assert len(angles) == 2
    for th in angles:
        _, _, b1, b2 = terms(PAPER, th, 0.0)
        gain0 = terms(PAPER, 0.0, 0.0)[2] * s.alpha1 + terms(PAPER, 0.0, 0.0)[3] * s.alpha2
        assert abs(s.alpha1 * b1 + s.alpha2 * b2) < 1e-12 * abs(gain0)
    assert math.isclose(abs(angles[0]), math.acos(PAPER.L / 0.45), rel_tol=1e-12)


class IdealSliding(Controller):
    """Equivalent control on the exact model plus S-dot = -lam S: the closed loop on S = 0."""

    name = "ideal"
    signal_names = ()

    def __init__(self, surface: Surface, p: CartPoleParams, yd: float, lam: float = 5.0):
        super().__init__({}, p, 1e-3, yd)
        self.s, self.lam = surface, lam

    def __call__(self, t, x):
        s, ueq, gs = self.s.equivalent(self.nominal, x, self.yd)
        return ueq - self.lam * s / gs


def test_check_surface_agrees_with_brute_force_simulation():
    rng = np.random.default_rng(7)
    checked = {True: 0, False: 0}
    tries = 0
    while min(checked.values()) < 6 and tries < 400:
        tries += 1
        p = CartPoleParams(M=rng.uniform(5, 30), m=rng.uniform(0.3, 3), L=rng.uniform(0.2, 1.0))
        c1, c2 = rng.uniform(0.3, 4, size=2)
        r = rng.uniform(0.2, 3) * p.L
        s = Surface(c1, c2, -1.0, -r)
        v = admissibility(s, p)
        top = max(re for re, _ in v["eigenvalues"])
        if abs(top) < 0.3:  # too close to the boundary for a 15 s simulation to tell
            continue
        if checked[v["stable"]] >= 6:
            continue
        x0 = (2.0 + 1e-3, 0.0, 1e-3, 0.0)
        res = simulate(AnalyticPlant(p, Scenario(), 1e-3), IdealSliding(s, p, 2.0), x0, 15000, dt=1e-3, yd=2.0,
                       theta_limit=math.pi / 2)
        x = res.x
        ok = ~np.isnan(x).any(axis=1)
        final = np.abs(x[ok][-1] - np.array([2.0, 0, 0, 0])).max()
        simulated_stable = (not res.diverged) and final < 1e-4
        assert simulated_stable == v["stable"], (p, s, v, final, res.reason)
        checked[v["stable"]] += 1
    assert min(checked.values()) >= 6


def test_check_surface_cli_json_and_exit_codes(capsys):
    assert main(["check-surface", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stable"] is True and len(out["eigenvalues"]) == 3 and len(out["singular_theta"]) == 2
    assert main(["check-surface", "--design", "paper", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["stable"] is False and out["singular_theta"] == []
    assert main(["check-surface", "--alpha1", "-1", "--alpha2", "-0.2", "--json"]) == 1  # r < L
    assert json.loads(capsys.readouterr().out)["stable"] is False


def test_run_refuses_the_printed_design_and_forced_it_falls(tmp_path, capsys):
    status = main(["run", "--controller", "smc-sat", "--design", "paper", "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert status == 2 and "not admissible" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a" / "trajectory.csv").exists()
    status = main(["run", "--controller", "smc-sat", "--design", "paper", "--force", "--duration", "3",
                   "--out", str(tmp_path / "b")])
    assert status == 1  # the run diverged
    m = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert m["diverged"] is True and 0.1 < m["t_fail"] < 1.5


def test_structural_offset_is_the_rest_point_of_the_disturbed_zero_dynamics():
    # docs/design.md §3: on S = 0 at rest, theta = -w/g and e1 = (a2 c2)/(a1 c1) w/g, w = a_y + L_eq a_theta,
    # whatever the controller; checked against closed-loop runs with a constant disturbance
    import nnsmc
    from nnsmc.model import CartPoleParams
    from nnsmc.surface import Surface, structural_offset

    for controller in ("smc", "smc-sat"):
        cfg = nnsmc.resolve(controller=controller, sets={"d1": "0.2"}, run_values={"mass_scale": "1.2"})
        res = nnsmc.run(cfg)
        surf = Surface.from_params(cfg.controller_params())
        predicted = structural_offset(surf, cfg.true_params(), (0.2, 0.0))
        e1, s_end = res.data[-1, 1] - 2.0, res.column("S")[-1]
        assert res.data[-1, 3] == pytest.approx(-0.2 / 9.81, rel=1e-3)  # theta = -w/g
        # sign(S) holds S near 0: the offset is the prediction; sat(S/phi) leaves a residual S in its layer,
        # which moves e1 by S / (alpha1 c1)
        if controller == "smc":  # S chatters about 0 (a sample of it is noise): the offset itself
            assert e1 == pytest.approx(predicted, rel=1e-2)
        else:
            assert e1 - s_end / (surf.alpha1 * surf.c1) == pytest.approx(predicted, rel=1e-3)
            assert abs(e1 - predicted) > 1e-3  # ... which is not small: the prediction is for S = 0
    q = CartPoleParams(J=0.01, l=0.2)  # a distributed pole: L_eq, not L
    surf = Surface(2.0, 4.0, -1.0, -0.45)
    assert structural_offset(surf, q, (0.0, 1.0)) == pytest.approx(0.9 * q.equivalent_length / q.g)
    assert q.equivalent_length == pytest.approx((0.01 + q.m * 0.04) / (q.m * 0.2))
