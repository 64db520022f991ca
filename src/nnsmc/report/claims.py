"""The six claims of the paper (docs/paper.md §5), judged by code from measured metrics.

Every verdict is a pure function of the run records, so a change in the
evidence changes the verdict (tests/test_claims.py shows it).  Thresholds are
declared here, once, and printed in the report beside each verdict.
"""

from __future__ import annotations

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

VERDICTS = ("holds", "partly", "does not hold")


@dataclass
class Claim:
    id: int
    text: str
    verdict: str
    rule: str
    numbers: dict[str, Any] = field(default_factory=dict)

    def as_json(self) -> dict[str, Any]:
        return {"id": self.id, "claim": self.text, "verdict": self.verdict, "rule": self.rule, "numbers": self.numbers}


def _select(records: Iterable[dict], **where: Any) -> list[dict]:
    return [r for r in records if all(r.get(k) == v for k, v in where.items())]


def _converged(r: dict) -> bool:
    m = r["metrics"]
    return (not m["diverged"]) and m["y_err_late_max"] is not None and m["y_err_late_max"] <= CONVERGED_Y


def _mean(values: list[float]) -> float | None:
    values = [v for v in values if v is not None]
    return sum(values) / len(values) if values else None


def _verdict(parts: list[bool]) -> str:
    if parts and all(parts):
        return "holds"
    return "partly" if any(parts) else "does not hold"


def judge(records: list[dict]) -> list[Claim]:
    """Verdicts of the six claims from the reproduction's run records.

    A record has ``controller``, ``plant``, ``scenario``, ``mass_scale``, ``design``,
    ``variant`` ("default" or "printed-switching"), ``metrics`` (metrics.json keys)
    and, for nnsmc, ``ueq_nn_rel_err``.
    """
    default = [r for r in records if r.get("design") == "default" and r.get("variant", "default") == "default"]
    claims: list[Claim] = []

    # 1. Convergence without perturbation.
    runs = [r for r in _select(default, scenario="none") if r["controller"] in ("smc", "smc-sat", "iansmc", "nnsmc")]
    per = {c: [_converged(r) for r in runs if r["controller"] == c] for c in ("smc", "smc-sat", "iansmc", "nnsmc")}
    ok = {c: (all(v) if v else False) for c, v in per.items()}
    claims.append(Claim(
        1, "All three controllers converge without perturbation (20 % mass error).",
        _verdict([ok["smc"] or ok["smc-sat"], ok["iansmc"], ok["nnsmc"]]),
        f"converged = not diverged and |y - yd| <= {CONVERGED_Y} m over the second half, in every run "
        "(mass x0.8 and x1.2, both plants)",
        {"converged_runs": {c: f"{sum(v)}/{len(v)}" for c, v in per.items()},
         "worst_late_error_m": {c: max((r["metrics"]["y_err_late_max"] or float("inf")) for r in runs if r["controller"] == c)
                                for c in per if per[c]}},
    ))

    # 2. Matched disturbances: SMC degrades, the NN controllers stay robust, IANSMC slightly better.
    def late(c: str, scen: str) -> float | None:
        rs = [r for r in _select(default, scenario=scen, controller=c)]
        if not rs or any(r["metrics"]["diverged"] for r in rs):
            return float("inf") if rs else None
        return _mean([r["metrics"]["y_err_late_max"] for r in rs])

    m_late = {c: late(c, "matched") for c in ("smc", "smc-sat", "iansmc", "nnsmc")}
    n_late = {c: late(c, "none") for c in ("smc", "smc-sat", "iansmc", "nnsmc")}
    matched = {c: [r for r in _select(default, scenario="matched", controller=c)] for c in ("iansmc", "nnsmc")}
    robust = all(rs and all(_converged(r) for r in rs) for rs in matched.values())
    nn_best = min(v for v in (m_late["iansmc"], m_late["nnsmc"]) if v is not None) if m_late["iansmc"] is not None else None
    smc_worst = max(v for v in (m_late["smc"], m_late["smc-sat"]) if v is not None) if m_late["smc"] is not None else None
    degrades = nn_best is not None and smc_worst is not None and smc_worst >= DEGRADE_FACTOR * nn_best
    ians_better = m_late["iansmc"] is not None and m_late["nnsmc"] is not None and m_late["iansmc"] < m_late["nnsmc"]
    claims.append(Claim(
        2, "Under matched disturbances SMC degrades while IANSMC and NNSMC stay robust, IANSMC slightly better.",
        _verdict([degrades, robust, ians_better]),
        f"mean over mass scales and plants of max |y - yd| in the second half; SMC degrades if its value is >= "
        f"{DEGRADE_FACTOR} x the best NN controller's; robust = every IANSMC/NNSMC run converged; IANSMC better = lower value",
        {"late_error_matched_m": m_late, "late_error_none_m": n_late,
         "smc_degrades": degrades, "nn_robust": robust, "iansmc_better_than_nnsmc": ians_better},
    ))

    # 3. IANSMC rejects the unmatched perturbation.
    rs = _select(default, scenario="unmatched", controller="iansmc")
    conv = bool(rs) and all(_converged(r) for r in rs)
    rejected = bool(rs) and all((r["metrics"]["y_err_final"] or float("inf")) <= REJECTED_Y for r in rs)
    claims.append(Claim(
        3, "IANSMC also rejects the unmatched perturbation.",
        "holds" if conv and rejected else "partly" if conv else "does not hold",
        f"holds: every unmatched IANSMC run converged (|y-yd| <= {CONVERGED_Y} m, second half) and ends within "
        f"{REJECTED_Y} m; partly: converged with a larger final offset",
        {"final_error_m": [r["metrics"]["y_err_final"] for r in rs], "late_error_m": [r["metrics"]["y_err_late_max"] for r in rs],
         "converged": conv},
    ))

    # 4. No chattering for IANSMC/NNSMC (as printed: sign switching); SMC needs saturation.
    def chat(c: str, variant: str) -> float | None:
        pool = records if variant == "printed-switching" else default
        return _mean([r["metrics"]["chattering"] for r in pool if r["controller"] == c and r.get("variant", "default") == variant
                      and r.get("design") == "default" and r["scenario"] in ("none", "matched") and r["mass_scale"] == 1.2])

    ref = chat("smc-sat", "default")
    values = {"smc (sign)": chat("smc", "default"), "smc-sat": ref,
              "iansmc (sign, as printed)": chat("iansmc", "printed-switching"),
              "nnsmc (sign, as printed)": chat("nnsmc", "printed-switching"),
              "iansmc (sat, default)": chat("iansmc", "default"), "nnsmc (sat, default)": chat("nnsmc", "default")}
    ratio = {k: (v / ref if (v is not None and ref) else None) for k, v in values.items()}
    smc_needs_sat = ratio["smc (sign)"] is not None and ratio["smc (sign)"] >= CHATTER_FACTOR
    nn_smooth = all(ratio[k] is not None and ratio[k] <= SMOOTH_FACTOR for k in ("iansmc (sign, as printed)", "nnsmc (sign, as printed)"))
    claims.append(Claim(
        4, "IANSMC and NNSMC show no chattering; SMC needs a saturation function.",
        _verdict([smc_needs_sat, nn_smooth]),
        f"chattering index = total variation of u per second, mean of scenarios none and matched at mass x1.2; "
        f"chatters if >= {CHATTER_FACTOR} x smc-sat's, smooth if <= {SMOOTH_FACTOR} x; IANSMC and NNSMC judged as printed (sign)",
        {"chattering_N_per_s": values, "ratio_to_smc_sat": ratio, "smc_needs_saturation": smc_needs_sat,
         "nn_controllers_smooth_as_printed": nn_smooth},
    ))

    # 5. The NN learns the equivalent control.
    rs = [r for r in _select(default, controller="nnsmc", scenario="matched") if r.get("ueq_nn_rel_err") is not None]
    errs = [r["ueq_nn_rel_err"] for r in rs]
    worst = max(errs) if errs else None
    claims.append(Claim(
        5, "The NN learns the equivalent control: ueq and ueqNN almost coincide.",
        "does not hold" if worst is None or worst > ROUGHLY_REL else "holds" if worst <= COINCIDE_REL else "partly",
        f"RMS(ueq_nn - ueq_true) / RMS(ueq_true) from t = 1 s, matched scenario, every mass and plant; ueq_true is "
        f"eq. 8 on the true plant with the disturbances; holds if <= {COINCIDE_REL}, partly if <= {ROUGHLY_REL}",
        {"relative_rms_error": errs,
         "relative_rms_vs_nominal_ueq": [r.get("ueq_nominal_rel_err") for r in rs]},
    ))

    # 6. Overall IANSMC compensates better than NNSMC and SMC.
    def score(c: str) -> float | None:
        rs = [r for r in default if r["controller"] == c and r["scenario"] in ("matched", "unmatched")]
        if not rs:
            return None
        if any(r["metrics"]["diverged"] for r in rs):
            return float("inf")
        return _mean([r["metrics"]["iae_y"] for r in rs])

    scores = {c: score(c) for c in ("smc", "smc-sat", "iansmc", "nnsmc")}
    others = [v for c, v in scores.items() if c != "iansmc" and v is not None]
    beats = [scores["iansmc"] is not None and scores["iansmc"] < v for v in others]
    claims.append(Claim(
        6, "Overall, IANSMC compensates the uncertainties better than NNSMC and SMC.",
        "holds" if beats and all(beats) else "partly" if any(beats) else "does not hold",
        "mean IAE of y over the perturbed runs (matched and unmatched, both masses, both plants); holds if IANSMC's is "
        "lowest, partly if it beats some",
        {"mean_iae_y_m_s": scores},
    ))
    return claims
