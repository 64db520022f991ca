"""The sensitivity of each verdict over a family of admissible designs (issue 13 §3)."""

from __future__ import annotations

import math

import pytest

from nnsmc.config import resolve
from nnsmc.report import claims as claims_mod
from nnsmc.report import sensitivity as sens
from nnsmc.report.runs import execute_record, reaching_authority
from nnsmc.surface import Surface, admissibility


@pytest.fixture(scope="module")
def designs():
    return sens.family(sens.N_DESIGNS)


def test_the_family_is_32_admissible_designs_with_equal_authority(designs):
    assert len(designs) == sens.N_DESIGNS >= 32
    seen = set()
    for d in designs:
        cfgs = {c: resolve(controller=c, design=sens.fair_design(c), sets=d.sets[c]) for c in d.sets}
        surfaces = {(s.c1, s.c2, s.alpha1, s.alpha2) for s in
                    (Surface.from_params(cfg.controller_params()) for cfg in cfgs.values())}
        assert len(surfaces) == 1  # one surface for every controller
        cfg = cfgs["smc"]
        assert admissibility(Surface.from_params(cfg.controller_params()), cfg.nominal_params())["stable"]
        auth = [reaching_authority(cfg) for cfg in cfgs.values()]
        assert max(auth) - min(auth) <= claims_mod.AUTHORITY_REL * max(auth), auth  # NNSMC's K follows eta
        for name, (lo, hi) in sens.FACTORS.items():
            assert lo <= d.factors[name] <= hi
        seen.add(tuple(sorted(d.factors.items())))
    assert len(seen) == len(designs)
    # every factor is spread over its range, not stuck at one value
    for name, (lo, hi) in sens.FACTORS.items():
        values = [d.factors[name] for d in designs]
        assert min(values) < lo + 0.25 * (hi - lo) and max(values) > hi - 0.25 * (hi - lo), name


def test_the_family_is_the_same_for_the_same_seed(designs):
    again = sens.family(sens.N_DESIGNS)
    assert [d.sets for d in again] == [d.sets for d in designs]
    other = sens.family(4, seed=1)
    assert [d.sets for d in other] != [d.sets for d in designs[:4]]


def test_the_deciding_factor_is_the_one_that_separates_the_flips():
    factors = [{name: 1.0 for name in sens.FACTORS} | {"eta": 0.5 + 0.05 * i, "phi": 1.0 + 0.01 * ((7 * i) % 11)}
               for i in range(20)]
    flipped = [f["eta"] < 0.8 for f in factors]  # the low reaching gains flip
    d = sens.deciding_factor(factors, flipped)
    assert d["parameter"] == "eta" and d["flips_when"] == "low" and d["explained"] == d["designs"] == 20
    assert 0.75 <= d["threshold"] < 0.8 and d["baseline"] == 14 and not d["weak"]
    one = sens.deciding_factor(factors, [i == 3 for i in range(20)])  # a lone flip: any extreme draw "explains" it
    assert one["baseline"] == 19 and one["weak"] and "weak: 19 by the majority alone" in sens.sensitivity_text(
        {"designs": 20, "counts": {"holds": 19, "partly": 1}, "depends_on_the_design": True, "deciding": one})
    flipped[-1] = True  # one flip the rule cannot explain
    d = sens.deciding_factor(factors, flipped)
    assert d["parameter"] == "eta" and d["explained"] == 19
    assert sens.deciding_factor(factors, [False] * 20) is None and sens.deciding_factor(factors, [True] * 20) is None


def test_counts_and_flips_against_the_fair_designs_verdicts(designs):
    verdicts = [["holds", "partly"] if i % 4 else ["holds", "does not hold"] for i in range(len(designs))]
    out = sens.analyse(verdicts, designs, ["holds", "partly"])
    assert out[0] == {"designs": len(designs), "counts": {"holds": len(designs)}, "same_as_fair_design": len(designs),
                      "depends_on_the_design": False, "deciding": None}
    assert out[1]["counts"] == {"partly": 24, "does not hold": 8} and out[1]["depends_on_the_design"]
    assert out[1]["deciding"]["parameter"] in sens.FACTORS
    claim = claims_mod.Claim(2, "x", "partly", "r", sensitivity=out[1])
    assert claim.reported == "depends on the design" and claim.as_json()["reported"] == "depends on the design"
    assert "depends on the design" in sens.sensitivity_text(out[1])
    assert sens.sensitivity_text(out[0]).startswith(f"the same over {len(designs)} designs")
    # a verdict with its reason ("not judged: unequal reaching authority ...") is counted by its word
    odd = sens.analyse([["not judged: unequal reaching authority {...}"]] + [["holds"]] * 3, designs[:4], ["holds"])
    assert odd[0]["counts"] == {"holds": 3, "not judged": 1}
    nodes = {"designs": 32, "counts": {"partly": 30, "holds": 2}, "depends_on_the_design": True,
             "deciding": {"parameter": "rbf_nodes", "flips_when": "high", "threshold": 0.0, "explained": 32,
                          "designs": 32, "baseline": 30, "weak": False}}
    assert "offset > +0" in sens.sensitivity_text(nodes)  # an integer offset, not a multiple


def test_one_design_is_judged_by_the_claims_own_rules(designs):
    d = designs[0]
    specs = sens.design_specs(d)
    assert len(specs) == 4 * 3 * 2 + 4 and all(s.plant == "analytic" for s in specs)
    records = [execute_record((s, 20.0, 0)) for s in specs]
    assert not any(k.startswith("_") for r in records for k in r)  # no trajectory comes back from a worker
    verdicts = sens.judge_design(records)
    assert len(verdicts) == 6 and all(v in claims_mod.VERDICTS for v in verdicts), verdicts
    assert "not judged" not in " ".join(verdicts)  # the family keeps the reaching authority equal
    # and the runs are those of the design: IANSMC's eta1 is the drawn one
    ians = next(r for r in records if r["controller"] == "iansmc")
    assert math.isclose(ians["params"]["eta1"]["value"], float(d.sets["iansmc"]["eta1"]))
