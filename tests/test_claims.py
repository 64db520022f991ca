"""Claim verdicts are computed from the evidence and change when it changes."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from nnsmc.metrics import METRIC_KEYS
from nnsmc.report.claims import judge


def _metrics(late=0.001, final=0.001, iae=1.0, chat=10.0, diverged=False):
    m = {k: 0.0 for k in METRIC_KEYS}
    m.update(y_err_late_max=late, y_err_final=final, iae_y=iae, chattering=chat, diverged=diverged,
             t_fail=1.0 if diverged else None)
    return m


def _records():
    """Synthetic evidence for which every claim holds."""
    recs = []
    for plant in ("analytic", "mujoco"):
        for ms in (0.8, 1.2):
            for c in ("smc", "smc-sat", "iansmc", "nnsmc"):
                for scen in ("none", "matched", "unmatched"):
                    late = {"none": 0.001, "matched": {"smc": 0.04, "smc-sat": 0.04, "iansmc": 0.01, "nnsmc": 0.02}[c],
                            "unmatched": 0.015}[scen]
                    chat = 1e5 if c == "smc" else 10.0
                    iae = {"iansmc": 1.0, "nnsmc": 2.0}.get(c, 3.0)
                    post_mean = {"iansmc": 0.01, "nnsmc": 0.02}.get(c, 0.03) * (1.0 + 0.1 * (ms - 1.0))
                    r = {"controller": c, "plant": plant, "scenario": scen, "mass_scale": ms, "design": "default",
                         "variant": "default", "metrics": _metrics(late, min(late, 0.01), iae, chat),
                         "authority": 2.0, "post": {"t_reach": 1.5, "y_err_post_max": late, "y_err_post_mean": post_mean}}
                    if c == "nnsmc":
                        r["ueq_nn_rel_err"], r["ueq_nominal_rel_err"] = 0.05, 1.0
                    recs.append(r)
            for c in ("iansmc", "nnsmc"):
                for scen in ("none", "matched"):
                    recs.append({"controller": c, "plant": plant, "scenario": scen, "mass_scale": 1.2, "design": "default",
                                 "variant": "printed-switching", "metrics": _metrics(chat=20.0)})
    return recs


def _verdicts(recs):
    return {c.id: c.verdict for c in judge(recs)}


def test_all_claims_hold_on_favourable_evidence():
    assert _verdicts(_records()) == {i: "holds" for i in range(1, 7)}


def test_a_diverged_run_breaks_claim_1():
    recs = _records()
    for r in recs:
        if r["controller"] == "nnsmc" and r["scenario"] == "none" and r["plant"] == "mujoco":
            r["metrics"] = _metrics(late=2.0, diverged=True)
    assert _verdicts(recs)[1] == "partly"


def test_claim_2_when_smc_does_not_degrade():
    recs = _records()
    for r in recs:
        if r["controller"] in ("smc", "smc-sat") and r["scenario"] == "matched":
            r["metrics"]["y_err_late_max"] = 0.005
    assert _verdicts(recs)[2] == "partly"


def test_claim_3_with_a_large_offset_and_with_divergence():
    recs = _records()
    for r in recs:
        if r["controller"] == "iansmc" and r["scenario"] == "unmatched":
            r["metrics"]["y_err_late_max"] = 0.04  # converged (<= 0.05 m), but not rejected, and worse than the rest
    claim = {c.id: c for c in judge(recs)}[3]
    assert claim.verdict == "partly" and claim.holding == ["IANSMC converges"]
    for r in recs:
        if r["controller"] == "iansmc" and r["scenario"] == "unmatched":
            r["metrics"]["diverged"] = True
    assert _verdicts(recs)[3] == "does not hold"


def test_claim_4_when_the_printed_nn_laws_chatter():
    recs = _records()
    for r in recs:
        if r["variant"] == "printed-switching":
            r["metrics"]["chattering"] = 5e4
    assert _verdicts(recs)[4] == "partly"


def test_claims_5_and_6_follow_the_numbers():
    recs = copy.deepcopy(_records())
    for r in recs:
        if r["controller"] == "nnsmc":
            r["ueq_nn_rel_err"] = 0.6
        if r["controller"] == "iansmc" and "post" in r:
            r["post"]["y_err_post_mean"] = 0.5  # after reaching, IANSMC is the worst
    v = _verdicts(recs)
    assert v[5] == "does not hold" and v[6] == "does not hold"


def test_claim_6_is_judged_after_reaching_not_on_the_whole_run():
    recs = copy.deepcopy(_records())
    for r in recs:
        if r["controller"] == "iansmc":
            r["metrics"]["iae_y"] = 10.0  # slow reaching (IAE over 0-20 s) ...
    assert _verdicts(recs)[6] == "holds"  # ... is not what claim 6 is about


def test_a_difference_within_the_resolution_is_a_tie():
    recs = copy.deepcopy(_records())
    rng = np.random.default_rng(0)
    noise = {}
    for r in recs:  # the same spread for everybody, case by case; IANSMC 1 % better on average
        key = (r["scenario"], r["mass_scale"])
        noise.setdefault(key, rng.normal(0.0, 0.005))
        if r["controller"] in ("smc", "smc-sat", "nnsmc", "iansmc") and r["variant"] == "default":
            base = 0.0297 if r["controller"] == "iansmc" else 0.03
            r["post"]["y_err_post_mean"] = base + noise[key] * (1.0 if r["controller"] == "iansmc" else -1.0)
    claim = {c.id: c for c in judge(recs)}[6]
    assert claim.verdict == "does not hold" and set(claim.numbers["ties"]) == {"smc", "smc-sat", "nnsmc"}
    assert claim.margin["absolute"] < 0  # the gap is inside the resolution: on the tie side


def test_unequal_reaching_authority_is_not_judged():
    # the protocol broken on purpose: IANSMC with half of SMC's reaching gain
    recs = copy.deepcopy(_records())
    for r in recs:
        if r["controller"] == "iansmc":
            r["authority"] = 1.0
    claims = {c.id: c for c in judge(recs)}
    for i in (2, 3, 5, 6):
        assert claims[i].verdict.startswith("not judged: unequal reaching authority"), claims[i].verdict
    assert claims[1].verdict == "holds" and not claims[2].numbers["protocol"]["equal"]


def test_margins_are_signed_towards_the_verdict():
    claims = {c.id: c for c in judge(_records())}
    m = claims[1].margin
    assert m["threshold"] == 0.05 and m["absolute"] == pytest.approx(0.05 - m["value"]) and m["absolute"] > 0
    for c in claims.values():
        assert c.margin and c.margin["relative"] is None or c.margin["relative"] > 0  # every claim holds here


def test_ties_are_resolved_by_a_bootstrap_over_paired_randomised_plants():
    import math

    import numpy as np

    from nnsmc.report.claims import RESOLUTION_K, resolution

    rng = np.random.default_rng(3)
    d = rng.normal(0.01, 0.002, 16)
    recs = [{"controller": c, "plant": "analytic", "scenario": "matched", "mass_scale": 1.0 + i / 100,
             "variant": f"spread{i:03d}", "v": float(x) if c == "a" else 0.0} for i, x in enumerate(d) for c in "ab"]
    got = resolution(recs, "a", "b", lambda r: r["v"])
    se = float(np.std(d, ddof=1)) / math.sqrt(len(d))
    assert abs(got - RESOLUTION_K * se) < 0.1 * RESOLUTION_K * se  # the bootstrap's SE is the textbook one, nearly
    assert got == resolution(recs, "a", "b", lambda r: r["v"])  # seeded: the same records, the same resolution
    # workers finish in any order: the resolution is that of the cases, not of the records' order
    for seed in range(3):
        shuffled = [recs[i] for i in np.random.default_rng(seed).permutation(len(recs))]
        assert resolution(shuffled, "a", "b", lambda r: r["v"]) == got
    # paired: a difference common to every plant is no spread at all
    shifted = [{**r, "v": r["v"] + (5.0 if r["controller"] == "a" else 0.0) + 0.3 * r["mass_scale"]} for r in recs]
    assert math.isclose(resolution(shifted, "a", "b", lambda r: r["v"]), got, rel_tol=1e-9)


def test_the_spread_is_the_fair_designs_on_cases_paired_across_controllers():
    from nnsmc.report import claims as claims_mod
    from nnsmc.report.runs import PAPER_CONTROLLERS, SPREAD_CASES, spread_specs

    specs = spread_specs()
    assert len(specs) == SPREAD_CASES * len(PAPER_CONTROLLERS) * 2 and len({s.run_id for s in specs}) == len(specs)
    for s in specs:
        assert s.plant == "analytic" and s.design == claims_mod.FAIR_DESIGN.get(s.controller, "default")
        assert 0.8 <= s.mass_scale <= 1.2 and s.scenario in ("matched", "unmatched")
    by_case = {}
    for s in specs:
        by_case.setdefault(s.variant, set()).add((s.mass_scale, s.sets))
    assert len(by_case) == SPREAD_CASES and all(len(v) == 1 for v in by_case.values())  # one plant per case
    assert len({next(iter(v)) for v in by_case.values()}) == SPREAD_CASES  # and the cases differ
