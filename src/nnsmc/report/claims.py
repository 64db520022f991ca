"""The six claims of the paper (docs/paper.md §5), judged by code from measured metrics.

Every verdict is a pure function of the run records, so a change in the
evidence changes the verdict (tests/test_claims.py shows it).  Thresholds are
declared here, once, and printed in the report beside each verdict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable

# A run has converged when |y - yd| stays within this over the second half (2.5 % of the 2 m step).
CONVERGED_Y = 0.05
# ...and rejected a disturbance when the final |y - yd| is within this (1 % of the step).
REJECTED_Y = 0.02
# "Degrades": the late error is at least this many times that of the best NN controller.
DEGRADE_FACTOR = 1.5
# Chattering index (total variation of u per second) relative to smc-sat in the same case.
CHATTER_FACTOR = 10.0
SMOOTH_FACTOR = 3.0
# "Almost coincide": RMS(ueq_nn - ueq_true) / RMS(ueq_true) after the first second.
COINCIDE_REL = 0.10
ROUGHLY_REL = 0.30

# Reaching authorities (docs/fairness.md §1) equal within this relative difference: one protocol.
AUTHORITY_REL = 1e-6
# A difference between two controllers smaller than RESOLUTION_K standard errors of their paired
# differences is a tie: over randomised plants when the judgement has them (the `spread` records of
# nnsmc.report.runs.spread_specs, a bootstrap), else over the cases (masses x scenarios, one plant:
# the two plants agree to 1e-12).
RESOLUTION_K = 2.0
BOOTSTRAP = 2000  # chosen: resamples of the paired differences (seeded: the same records give the same resolution)
FAIR_DESIGN = {"iansmc": "tuned", "nnsmc": "tuned"}  # the rest: default (docs/fairness.md)

VERDICTS = ("holds", "partly", "does not hold", "not judged")
MODEL_TARGET = "model-target"  # the NNSMC variant that learns the nominal model's ueq (nnsmc.report.runs)


@dataclass
class Claim:
    id: int
    text: str
    verdict: str
    rule: str
    numbers: dict[str, Any] = field(default_factory=dict)
    # sub-part -> held?; "partly" names those that hold
    parts: dict[str, bool] = field(default_factory=dict)
    # how far the deciding number is from flipping the verdict (margin())
    margin: dict[str, Any] = field(default_factory=dict)
    # the verdict over a family of admissible designs (nnsmc.report.sensitivity.analyse)
    sensitivity: dict[str, Any] = field(default_factory=dict)

    @property
    def reported(self) -> str:
        """The verdict as reported: "depends on the design" when it flips inside the family."""
        return "depends on the design" if self.sensitivity.get("depends_on_the_design") else self.verdict

    @property
    def holding(self) -> list[str]:
        return [k for k, v in self.parts.items() if v]

    def as_json(self) -> dict[str, Any]:
        return {"id": self.id, "claim": self.text, "verdict": self.verdict, "rule": self.rule, "numbers": self.numbers,
                "parts": self.parts, "holding": self.holding, "margin": self.margin,
                "sensitivity": self.sensitivity, "reported": self.reported}


def margin(name: str, value: float | None, threshold: float, holds_below: bool = True) -> dict[str, Any]:
    """How far ``value`` is from ``threshold``, signed so that a positive margin is on the side that
    holds (``value < threshold`` when ``holds_below``), absolute and relative to the threshold."""
    if value is None or not math.isfinite(value):
        return {"number": name, "value": value, "threshold": threshold, "absolute": None, "relative": None}
    d = (threshold - value) if holds_below else (value - threshold)
    return {"number": name, "value": value, "threshold": threshold, "absolute": d,
            "relative": d / abs(threshold) if threshold else None}


def margin_text(m: dict) -> str:
    """A claim's margin in words: its deciding number, the threshold and the distance (:func:`margin`)."""
    if not m:
        return "n/a"
    if m.get("absolute") is None:
        return f"{m['number']}: n/a"
    rel = "" if m.get("relative") is None else f", {m['relative']:+.0%}"
    return f"{m['number']}: {m['value']:.4g} against {m['threshold']:.4g} (margin {m['absolute']:+.3g}{rel})"


def _closest(*margins: dict[str, Any]) -> dict[str, Any]:
    """The sub-part's margin nearest to flipping (smallest |relative|), the claim's margin."""
    known = [m for m in margins if m.get("relative") is not None]
    return min(known, key=lambda m: abs(m["relative"])) if known else (margins[0] if margins else {})


def fair_records(records: list[dict]) -> tuple[list[dict], bool]:
    """The runs the claims are judged on: each controller in its fair design (``FAIR_DESIGN``, else
    ``default``), the default switching and adaptation; and whether every fair design was there."""
    designs = {r["controller"]: r.get("design") for r in records}
    have = all(any(r["controller"] == c and r.get("design") == d for r in records)
               for c, d in FAIR_DESIGN.items() if c in designs)
    chosen = {c: (FAIR_DESIGN.get(c, "default") if have else "default") for c in designs}
    return [r for r in records if r.get("variant", "default") == "default" and r.get("design") == chosen[r["controller"]]], have


def protocol(records: list[dict], controllers: Iterable[str] = ("smc", "smc-sat", "iansmc", "nnsmc")) -> dict[str, Any]:
    """Equal reaching authority (docs/fairness.md §1) across ``controllers`` in ``records``."""
    auth = {}
    for c in controllers:  # those that ran; one value each, or the list of the different ones
        vals = {r.get("authority") for r in records if r["controller"] == c}
        if vals:
            auth[c] = vals.pop() if len(vals) == 1 else sorted(v for v in vals if v is not None)
    known = [v for v in auth.values() if isinstance(v, float)]
    equal = bool(known) and len(known) == len(auth) and max(known) - min(known) <= AUTHORITY_REL * max(known)
    return {"authority": auth, "equal": equal}


def resolution(records: list[dict], a: str, b: str, number: Any) -> float | None:
    """``RESOLUTION_K`` standard errors of the mean paired difference ``number(a) - number(b)`` over the
    cases both controllers ran (one plant; a case is a scenario, a mass and a variant, so each
    randomised plant of the spread is one): below it, the two are tied.  The standard error is the
    spread of :data:`BOOTSTRAP` resampled means (seeded) when there are at least 8 cases, else the
    textbook ``sd / sqrt(n)``."""
    def cases(c: str) -> dict[tuple, float]:
        return {(r["scenario"], r["mass_scale"], r.get("variant")): number(r) for r in records if r["controller"] == c
                and r["plant"] == "analytic" and number(r) is not None}

    ca, cb = cases(a), cases(b)
    d = [ca[k] - cb[k] for k in sorted(ca, key=str) if k in cb]  # one order, whatever the records'
    if len(d) < 2:
        return None
    if len(d) >= 8:
        import numpy as np

        rng = np.random.default_rng(0)
        means = np.asarray(d)[rng.integers(0, len(d), size=(BOOTSTRAP, len(d)))].mean(axis=1)
        return RESOLUTION_K * float(np.std(means, ddof=1))
    mean = sum(d) / len(d)
    sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1))
    return RESOLUTION_K * sd / math.sqrt(len(d))


def _select(records: Iterable[dict], **where: Any) -> list[dict]:
    return [r for r in records if all(r.get(k) == v for k, v in where.items())]


def _converged(r: dict) -> bool:
    m = r["metrics"]
    return (not m["diverged"]) and m["y_err_late_max"] is not None and m["y_err_late_max"] <= CONVERGED_Y


def _mean(values: list[float]) -> float | None:
    values = [v for v in values if v is not None]
    return sum(values) / len(values) if values else None


def _verdict(parts: list[bool] | dict[str, bool]) -> str:
    parts = list(parts.values()) if isinstance(parts, dict) else parts
    if parts and all(parts):
        return "holds"
    return "partly" if any(parts) else "does not hold"


def judge(records: list[dict], spread: list[dict] | None = None) -> list[Claim]:
    """Verdicts of the six claims from the reproduction's run records, under the fair protocol.

    A record has ``controller``, ``plant``, ``scenario``, ``mass_scale``, ``design``,
    ``variant`` ("default" or "printed-switching"), ``metrics`` (metrics.json keys),
    ``authority`` (:func:`nnsmc.report.runs.reaching_authority`), ``post``
    (:func:`nnsmc.report.runs.post_reaching`), ``structural_offset``
    (:func:`nnsmc.report.runs.predicted_offset`) and, for nnsmc, ``ueq_nn_rel_err``.
    The claims are judged on :func:`fair_records`; the claims that compare controllers
    (2, 3, 5, 6) are "not judged" when their reaching authorities differ (:func:`protocol`).
    ``spread``: the fair designs on randomised plants (:func:`nnsmc.report.runs.spread_specs`); the
    resolutions of ties come from them when given, else from the cases of ``records``.
    """
    fair, complete = fair_records(records)
    claims = _judge(fair, records, complete, enforce=True, spread=spread)
    if complete:  # the same rules on the default designs (IANSMC's halved eta): how much the verdicts owe the design
        default = [r for r in records if r.get("variant", "default") == "default" and r.get("design") == "default"]
        for c, d in zip(claims, _judge(default, records, False, enforce=False, spread=spread)):
            c.numbers["verdict_on_default_designs"] = d.verdict
    return claims


def _judge(fair: list[dict], records: list[dict], complete: bool, enforce: bool,
           spread: list[dict] | None = None) -> list[Claim]:
    proto = protocol(fair)

    def noise(scenarios: tuple[str, ...], judged: list[dict]) -> list[dict]:
        """The records a resolution is drawn from: the randomised plants of these scenarios, else ``judged``."""
        return [r for r in spread if r["scenario"] in scenarios] if spread else judged
    proto["fair_designs"] = complete
    unequal = enforce and not proto["equal"]
    why = f"not judged: unequal reaching authority {proto['authority']} (docs/fairness.md)"
    claims: list[Claim] = []
    ctrls = ("smc", "smc-sat", "iansmc", "nnsmc")

    def post(r: dict, key: str) -> float | None:
        return (r.get("post") or {}).get(key)

    def structural(scen: str) -> dict | None:
        """The offset docs/design.md §3 predicts for any controller on this surface (runs.predicted_offset)."""
        return next((r["structural_offset"] for r in fair if r["scenario"] == scen and r.get("structural_offset")), None)

    # 1. Convergence without perturbation.
    runs = [r for r in _select(fair, scenario="none") if r["controller"] in ctrls]
    per = {c: [_converged(r) for r in runs if r["controller"] == c] for c in ctrls}
    ok = {c: (all(v) if v else False) for c, v in per.items()}
    worst = {c: max((r["metrics"]["y_err_late_max"] or float("inf")) for r in runs if r["controller"] == c)
             for c in per if per[c]}
    parts = {"SMC converges": ok["smc"] or ok["smc-sat"], "IANSMC converges": ok["iansmc"], "NNSMC converges": ok["nnsmc"]}
    claims.append(Claim(
        1, "All three controllers converge without perturbation (20 % mass error).", _verdict(parts),
        f"converged = not diverged and |y - yd| <= {CONVERGED_Y} m over the second half, in every run "
        "(mass x0.8 and x1.2, both plants)",
        {"converged_runs": {c: f"{sum(v)}/{len(v)}" for c, v in per.items()}, "worst_late_error_m": worst},
        parts, _closest(*(margin(f"worst late |y - yd| of {c} [m]", worst.get(c), CONVERGED_Y) for c in ctrls)),
    ))

    # 2. Matched disturbances: SMC degrades, the NN controllers stay robust, IANSMC slightly better.
    def late(c: str, scen: str) -> float | None:
        rs = _select(fair, scenario=scen, controller=c)
        if not rs or any(r["metrics"]["diverged"] for r in rs):
            return float("inf") if rs else None
        return _mean([r["metrics"]["y_err_late_max"] for r in rs])

    def late_of(r: dict) -> float | None:
        return None if r["metrics"]["diverged"] else r["metrics"]["y_err_late_max"]

    matched = [r for r in _select(fair, scenario="matched")]
    m_late = {c: late(c, "matched") for c in ctrls}
    robust = all(rs and all(_converged(r) for r in rs) for rs in
                 ([r for r in matched if r["controller"] == c] for c in ("iansmc", "nnsmc")))
    nn_best = min((v for v in (m_late["iansmc"], m_late["nnsmc"]) if v is not None), default=None)
    smc_worst = max((v for v in (m_late["smc"], m_late["smc-sat"]) if v is not None), default=None)
    degrades = nn_best is not None and smc_worst is not None and smc_worst >= DEGRADE_FACTOR * nn_best
    res2 = resolution(noise(("matched",), matched), "iansmc", "nnsmc", late_of)
    gap2 = None if m_late["iansmc"] is None or m_late["nnsmc"] is None else m_late["nnsmc"] - m_late["iansmc"]
    ians_better = gap2 is not None and res2 is not None and gap2 > res2
    # the second half must lie in the sliding phase for the late error to be a post-reaching number
    reached = [post(r, "t_reach") for r in matched if r["controller"] in ctrls]
    parts = {"SMC degrades": degrades, "IANSMC and NNSMC stay robust": robust, "IANSMC slightly better": ians_better}
    claims.append(Claim(
        2, "Under matched disturbances SMC degrades while IANSMC and NNSMC stay robust, IANSMC slightly better.",
        why if unequal else _verdict(parts),
        f"max |y - yd| over the second half (every run is sliding by then: |S| <= phi from t_reach), mean over "
        f"masses and plants; SMC degrades if its value is >= {DEGRADE_FACTOR} x the best NN controller's; robust = "
        f"every IANSMC/NNSMC run converged; IANSMC better = lower by more than the resolution ({RESOLUTION_K:g} "
        "standard errors of the paired differences over the cases)",
        {"late_error_matched_m": m_late, "structural_offset_matched_m": structural("matched"),
         "resolution_m": res2, "nnsmc_minus_iansmc_m": gap2,
         "latest_t_reach_s": max((t for t in reached if t is not None), default=None),
         "all_sliding_by_half_time": all(t is not None and t <= 10.0 for t in reached)},
        parts, _closest(margin("SMC's late error / best NN's", None if not nn_best or smc_worst is None else smc_worst / nn_best,
                               DEGRADE_FACTOR, holds_below=False),
                        margin("NNSMC - IANSMC late error [m]", gap2, res2 or 0.0, holds_below=False)),
    ))

    # 3. IANSMC rejects the unmatched perturbation.
    unm = _select(fair, scenario="unmatched")
    rs = [r for r in unm if r["controller"] == "iansmc"]
    conv = bool(rs) and all(_converged(r) for r in rs)
    ians_late = max((late_of(r) if late_of(r) is not None else float("inf") for r in rs), default=None)
    rejected = ians_late is not None and ians_late <= REJECTED_Y
    others = {c: _mean([late_of(r) for r in unm if r["controller"] == c]) for c in ("smc", "smc-sat", "nnsmc")}
    best_other = min((v for v in others.values() if v is not None), default=None)
    ians_mean = _mean([late_of(r) for r in rs])
    res3 = resolution(noise(("unmatched",), unm), "iansmc",
                      min(others, key=lambda c: others[c] if others[c] is not None else math.inf), late_of)
    not_worse = ians_mean is not None and best_other is not None and res3 is not None and ians_mean - best_other <= res3
    parts = {"IANSMC converges": conv, f"its late error <= {REJECTED_Y} m": rejected,
             "no worse than the others": not_worse}
    claims.append(Claim(
        3, "IANSMC also rejects the unmatched perturbation.", why if unequal else _verdict(parts),
        f"every unmatched IANSMC run converged; its largest max |y - yd| over the second half (sliding) is <= "
        f"{REJECTED_Y} m; and its mean is not above the best other controller's by more than the resolution",
        {"late_error_m": [late_of(r) for r in rs], "final_error_m": [r["metrics"]["y_err_final"] for r in rs],
         "late_error_others_mean_m": others, "structural_offset_unmatched_m": structural("unmatched"),
         "resolution_m": res3},
        parts, _closest(margin("IANSMC's largest late error [m]", ians_late, REJECTED_Y),
                        margin("IANSMC - best other late error [m]", None if ians_mean is None or best_other is None
                               else ians_mean - best_other, res3 or 0.0)),
    ))

    # 4. No chattering for IANSMC/NNSMC (as printed: sign switching); SMC needs saturation.
    def chat(c: str, variant: str) -> float | None:
        design = FAIR_DESIGN.get(c, "default") if complete else "default"
        design = "default" if variant == "printed-switching" else design
        return _mean([r["metrics"]["chattering"] for r in records if r["controller"] == c and r.get("variant", "default") == variant
                      and r.get("design") == design and r["scenario"] in ("none", "matched") and r["mass_scale"] == 1.2])

    ref = chat("smc-sat", "default")
    values = {"smc (sign)": chat("smc", "default"), "smc-sat": ref,
              "iansmc (sign, as printed)": chat("iansmc", "printed-switching"),
              "nnsmc (sign, as printed)": chat("nnsmc", "printed-switching"),
              "iansmc (sat)": chat("iansmc", "default"), "nnsmc (sat)": chat("nnsmc", "default")}
    ratio = {k: (v / ref if (v is not None and ref) else None) for k, v in values.items()}
    smc_needs_sat = ratio["smc (sign)"] is not None and ratio["smc (sign)"] >= CHATTER_FACTOR
    printed = ("iansmc (sign, as printed)", "nnsmc (sign, as printed)")
    nn_smooth = all(ratio[k] is not None and ratio[k] <= SMOOTH_FACTOR for k in printed)
    parts = {"SMC with sign(S) chatters": smc_needs_sat, "IANSMC and NNSMC as printed are smooth": nn_smooth}
    claims.append(Claim(
        4, "IANSMC and NNSMC show no chattering; SMC needs a saturation function.", _verdict(parts),
        f"chattering index = total variation of u per second, mean of scenarios none and matched at mass x1.2; "
        f"chatters if >= {CHATTER_FACTOR} x smc-sat's, smooth if <= {SMOOTH_FACTOR} x; IANSMC and NNSMC judged as printed (sign)",
        {"chattering_N_per_s": values, "ratio_to_smc_sat": ratio},
        parts, _closest(margin("smc (sign) / smc-sat", ratio["smc (sign)"], CHATTER_FACTOR, holds_below=False),
                        *(margin(f"{k} / smc-sat", ratio[k], SMOOTH_FACTOR) for k in printed)),
    ))

    # 5. The NN learns the equivalent control, judged in the sliding phase.
    rs = [r for r in _select(fair, controller="nnsmc", scenario="matched")]
    errs = [r.get("ueq_nn_rel_err") for r in rs]
    worst5 = max(errs) if errs and all(e is not None for e in errs) else None
    verdict5 = "does not hold" if worst5 is None or worst5 > ROUGHLY_REL else "holds" if worst5 <= COINCIDE_REL else "partly"
    claims.append(Claim(
        5, "The NN learns the equivalent control: ueq and ueqNN almost coincide.", why if unequal else verdict5,
        f"RMS(ueq_nn - ueq_true) / RMS(ueq_true) over the sliding phase (from t_reach, when |S| <= phi for good), "
        f"matched scenario, every mass and plant; ueq_true is eq. 8 on the true plant with the disturbances; "
        f"holds if <= {COINCIDE_REL}, partly if <= {ROUGHLY_REL}",
        {"relative_rms_error": errs, "t_reach_s": [post(r, "t_reach") for r in rs],
         "relative_rms_vs_nominal_ueq": [r.get("ueq_nominal_rel_err") for r in rs],
         "design": rs[0].get("design") if rs else None,
         # NNSMC as the paper implies it (its network learns the nominal model's ueq): how close it comes
         # to what it learns, and to the true ueq the claim is judged on (docs/fairness.md §6)
         **({"model_target_variant": {"relative_rms_vs_true_ueq": [r.get("ueq_nn_rel_err") for r in mt],
                                      "relative_rms_vs_model_ueq": [r.get("ueq_nn_vs_model_rel_err") for r in mt]}}
            if (mt := [r for r in records if r["controller"] == "nnsmc" and r.get("variant") == MODEL_TARGET
                       and r["scenario"] == "matched"]) else {})},
        {}, margin("worst relative RMS error", worst5, COINCIDE_REL if verdict5 == "holds" else ROUGHLY_REL),
    ))

    # 6. Overall IANSMC compensates better: mean |y - yd| after reaching, over the perturbed runs.
    pert = [r for r in fair if r["scenario"] in ("matched", "unmatched") and r["controller"] in ctrls]

    def comp(r: dict) -> float | None:
        return None if r["metrics"]["diverged"] else post(r, "y_err_post_mean")

    def score(c: str) -> float | None:
        rs = [r for r in pert if r["controller"] == c]
        if not rs:
            return None
        return float("inf") if any(comp(r) is None for r in rs) else _mean([comp(r) for r in rs])

    scores = {c: score(c) for c in ctrls}
    res6 = {c: resolution(noise(("matched", "unmatched"), pert), "iansmc", c, comp) for c in ctrls if c != "iansmc"}
    gaps = {c: (None if scores[c] is None or scores["iansmc"] is None else scores[c] - scores["iansmc"]) for c in res6}
    beats = {c: gaps[c] is not None and res6[c] is not None and gaps[c] > res6[c] for c in res6}
    ties = [c for c in res6 if gaps[c] is not None and res6[c] is not None and abs(gaps[c]) <= res6[c]]
    parts = {f"IANSMC better than {c}": beats[c] for c in beats}
    claims.append(Claim(
        6, "Overall, IANSMC compensates the uncertainties better than NNSMC and SMC.",
        why if unequal else _verdict(parts),
        "mean |y - yd| after reaching (from t_reach to the end of each run), mean over the perturbed runs (matched "
        "and unmatched, both masses, both plants); IANSMC better than another controller if lower by more than the "
        "resolution (a smaller difference is a tie)",
        {"mean_post_reaching_error_m": scores, "resolution_m": res6, "others_minus_iansmc_m": gaps, "ties": ties,
         "structural_offset_m": {s: structural(s) for s in ("matched", "unmatched")}},
        parts, _closest(*(margin(f"{c} - IANSMC [m]", gaps[c], res6[c] or 0.0, holds_below=False) for c in res6)),
    ))
    for c in claims:
        c.numbers["protocol"] = proto
        if c.id in (2, 3, 6):
            c.numbers["resolution_from"] = (f"{len({r['variant'] for r in spread})} randomised plants per controller "
                                            "and scenario (bootstrap)" if spread else "the cases of the run matrix")
    return claims
