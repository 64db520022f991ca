"""Claim verdicts are computed from the evidence and change when it changes."""

from __future__ import annotations

import copy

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
                    r = {"controller": c, "plant": plant, "scenario": scen, "mass_scale": ms, "design": "default",
                         "variant": "default", "metrics": _metrics(late, min(late, 0.01), iae, chat)}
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
            r["metrics"]["y_err_final"] = 0.04
    assert _verdicts(recs)[3] == "partly"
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
        if r["controller"] == "iansmc":
            r["metrics"]["iae_y"] = 10.0
    v = _verdicts(recs)
    assert v[5] == "does not hold" and v[6] == "does not hold"
