"""How each claim's verdict depends on the design: the claims judged again over a family of
admissible designs and tunings (issue 13 §3; docs/fairness.md §4).

Every design of the family starts from the fair designs the claims are judged on (SMC's
default, IANSMC's and NNSMC's ``tuned``) and scales, by factors drawn from one scrambled Sobol
sequence (:data:`FACTORS`, all ``chosen``):

* the surface slopes ``c1``, ``c2`` of every controller (a draw whose surface is not
  admissible on the nominal plant is skipped: the family holds admissible designs only);
* the boundary layer ``phi`` and the reaching gain ``eta`` of every controller, NNSMC's ``K``
  following as ``eta / |g_S(0)|`` on the drawn surface, so the reaching authority stays equal;
* IANSMC's weight rate ``eta1`` and NNSMC's learning rate ``gamma``;
* both networks' layout: the node count (one node or one node per axis fewer or more), the
  span and the width of the centres.

Each design runs the claims' cases on the analytic plant (the MuJoCo twin agrees with it
to round-off on these laws: REPORT.md's plant table) and is judged by the very rules of
:func:`nnsmc.report.claims.judge`.  A verdict that is not the same over the whole family
"depends on the design"; the deciding parameter is the factor whose one threshold best tells
the designs that flip from those that keep it (:func:`deciding_factor`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

from ..config import resolve
from ..surface import Surface, admissibility
from . import claims as claims_mod
from .runs import MASS_SCALES, PAPER_CONTROLLERS, SCENARIOS, RunSpec, execute_record, start_jobs

N_DESIGNS = 32  # chosen: issue 13's floor, a power of two for the Sobol sequence
SEED = 0  # chosen: the Sobol scrambling seed

# factor -> (low, high) of the multiplicative factor (log-uniform), or of the integer offset
FACTORS: dict[str, tuple[float, float]] = {
    "c1": (0.7, 1.4), "c2": (0.7, 1.4),  # the surface of every controller
    "phi": (0.5, 2.0), "eta": (0.5, 2.0),  # every controller; NNSMC's K = eta / |g_S(0)|
    "eta1": (0.25, 4.0),  # IANSMC's weight rate
    "gamma": (0.25, 4.0),  # NNSMC's learning rate
    "rbf_nodes": (-1, 1),  # IANSMC's node count and NNSMC's nodes per axis: an integer offset
    "rbf_span": (0.5, 2.0), "rbf_width": (0.5, 2.0),  # both networks
}
INTEGER_FACTORS = ("rbf_nodes",)
NN_SPANS = ("rbf_span_ydot", "rbf_span_theta", "rbf_span_thetadot")  # NNSMC's spans, scaled alike


@dataclass(frozen=True)
class Design:
    """One design of the family: its factors and the parameters of each controller they give."""

    index: int
    factors: dict[str, float]
    sets: dict[str, dict[str, str]]  # controller -> --set values over its fair design


def fair_design(controller: str) -> str:
    return claims_mod.FAIR_DESIGN.get(controller, "default")


def _unit_to_factor(name: str, u: float) -> float:
    lo, hi = FACTORS[name]
    if name in INTEGER_FACTORS:
        return float(min(int(u * (hi - lo + 1)), int(hi - lo)) + lo)
    return math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))


def _clip(controller: str, name: str, value: float) -> float:
    """Keep a node count inside the controller's tuning range (``TUNE``); the continuous factors
    are not clipped, so that each scales both networks alike on both sides."""
    from ..controllers import controller_class

    t = getattr(controller_class(controller), "TUNE", {}).get(name)
    return value if t is None else min(max(value, t.low), t.high)


def design_sets(factors: dict[str, float]) -> dict[str, dict[str, str]] | None:
    """Each controller's parameters under ``factors`` (``--set`` values over its fair design), or
    ``None`` when the drawn surface is not admissible on the nominal plant."""
    out: dict[str, dict[str, str]] = {}
    for c in PAPER_CONTROLLERS:
        g = resolve(controller=c, design=fair_design(c)).controller_params()
        v: dict[str, float] = {"c1": g["c1"] * factors["c1"], "c2": g["c2"] * factors["c2"],
                               "phi": g["phi"] * factors["phi"]}
        if "eta" in g:
            v["eta"] = g["eta"] * factors["eta"]
        if c == "iansmc":
            v["eta1"] = g["eta1"] * factors["eta1"]
            v["rbf_nodes"] = _clip(c, "rbf_nodes", g["rbf_nodes"] + factors["rbf_nodes"])
            v["rbf_span"] = g["rbf_span"] * factors["rbf_span"]
            v["rbf_width"] = g["rbf_width"] * factors["rbf_width"]
        if c == "nnsmc":
            v["gamma"] = g["gamma"] * factors["gamma"]
            v["rbf_per_dim"] = _clip(c, "rbf_per_dim", g["rbf_per_dim"] + factors["rbf_nodes"])
            for s in NN_SPANS:
                v[s] = g[s] * factors["rbf_span"]
            v["rbf_width"] = g["rbf_width"] * factors["rbf_width"]
        out[c] = {k: (str(int(x)) if k in ("rbf_nodes", "rbf_per_dim") else repr(float(x))) for k, x in v.items()}
    cfg = resolve(controller="smc", sets=out["smc"])
    surf = Surface.from_params(cfg.controller_params())
    if not admissibility(surf, cfg.nominal_params())["stable"]:
        return None
    # NNSMC's switching gain in newtons: the authority eta of the others on the drawn surface
    eta = float(out["smc"]["eta"])
    _, _, gain = surf.equivalent(cfg.nominal_params(), (0.0, 0.0, 0.0, 0.0), 0.0)
    out["nnsmc"]["K"] = repr(eta / abs(gain))
    return out


def family(n: int = N_DESIGNS, seed: int = SEED) -> list[Design]:
    """The first ``n`` admissible designs of the scrambled Sobol sequence over :data:`FACTORS`."""
    from scipy.stats import qmc

    names = list(FACTORS)
    points = qmc.Sobol(d=len(names), scramble=True, seed=seed).random_base2(max(2 + (4 * n - 1).bit_length(), 1))
    designs: list[Design] = []
    for u in points:
        factors = {k: _unit_to_factor(k, float(x)) for k, x in zip(names, u)}
        sets = design_sets(factors)
        if sets is not None:
            designs.append(Design(len(designs), factors, sets))
            if len(designs) == n:
                return designs
    raise RuntimeError(f"only {len(designs)} of {len(points)} drawn designs are admissible, {n} wanted")


def design_specs(d: Design) -> list[RunSpec]:
    """The claims' cases for one design, on the analytic plant: the paper's controllers in every
    scenario and mass, and the NN controllers with the printed sign(S) (claim 4)."""
    tag = f"sens{d.index:04d}"

    def sets(c: str, *extra: tuple[str, str]) -> tuple[tuple[str, Any], ...]:
        return tuple(sorted(d.sets[c].items())) + extra

    specs = [RunSpec(c, "analytic", s, ms, design=fair_design(c), variant=tag, sets=sets(c))
             for c in PAPER_CONTROLLERS for s in SCENARIOS for ms in MASS_SCALES]
    specs += [RunSpec(c, "analytic", s, 1.2, design=fair_design(c), variant=f"{tag}-printed-switching",
                      sets=sets(c, ("switch", "sign"))) for c in ("iansmc", "nnsmc") for s in ("none", "matched")]
    return specs


def judge_design(records: list[dict], spread: list[dict] | None = None) -> list[str]:
    """The six verdicts of one design's records, by the rules of :func:`nnsmc.report.claims.judge`
    (with the fair designs' ``spread`` for the resolution of ties, as the main table)."""
    relabelled = []
    for r in records:
        printed = r["variant"].endswith("printed-switching")
        relabelled.append({**r, "design": "default", "variant": "printed-switching" if printed else "default"})
    return [c.verdict for c in claims_mod.judge(relabelled, spread)]


def deciding_factor(factors: list[dict[str, float]], flipped: list[bool]) -> dict[str, Any] | None:
    """The one-factor rule that best tells the flipped designs from the others: the factor and
    threshold (``value <= threshold`` flips, or ``> threshold``) that classify the most designs
    right (a decision stump; the first factor of :data:`FACTORS` wins a tie)."""
    if not any(flipped) or all(flipped):
        return None
    best: dict[str, Any] | None = None
    for name in FACTORS:
        xs = np.array([f[name] for f in factors])
        for th in np.unique(xs)[:-1]:  # above the largest value nothing would be "high"
            for side in ("low", "high"):
                pred = xs <= th if side == "low" else xs > th
                explained = int(np.sum(pred == np.array(flipped)))
                if best is None or explained > best["explained"]:
                    best = {"parameter": name, "flips_when": side, "threshold": float(th), "explained": explained,
                            "designs": len(xs)}
    if best is not None:
        # "nothing flips" (or "everything flips") already explains the larger group: a rule that beats
        # it by at most one design ties the flips to an extreme draw, not to the parameter
        best["baseline"] = max(sum(flipped), len(flipped) - sum(flipped))
        best["weak"] = best["explained"] - best["baseline"] <= 1
    return best


def analyse(verdicts: list[list[str]], designs: list[Design], reference: list[str]) -> list[dict[str, Any]]:
    """Per claim: the counts per verdict over the family, whether it flips against ``reference``
    (the fair designs' verdicts), and the deciding factor."""
    out = []
    for i, ref in enumerate(reference):
        vs = [v[i].split(":")[0] for v in verdicts]  # "not judged: unequal ..." counts as "not judged"
        counts = {k: vs.count(k) for k in claims_mod.VERDICTS if vs.count(k)}
        flipped = [v != ref for v in vs]
        flips = any(flipped)
        out.append({"designs": len(vs), "counts": counts, "same_as_fair_design": len(vs) - sum(flipped),
                    "depends_on_the_design": flips,
                    "deciding": deciding_factor([d.factors for d in designs], flipped) if flips else None})
    return out


def start_family(n: int = N_DESIGNS, workers: int = 1, duration: float = 20.0,
                 seed: int = 0) -> tuple[list[Design], int, Iterator[dict]]:
    """Draw the family and start its runs (:func:`.runs.start_jobs`: in the shared pool, else once the
    records are iterated): the designs, the number of runs, their records (in the designs' order)."""
    designs = family(n)
    jobs = [(s, duration, seed) for d in designs for s in design_specs(d)]
    return designs, len(jobs), start_jobs(execute_record, jobs, workers, chunksize=4)


def finish_family(designs: list[Design], records: list[dict], reference: list[str],
                  spread: list[dict] | None = None) -> dict[str, Any]:
    """Judge the runs of :func:`start_family`: ``{"designs", "verdicts", "claims", ...}``."""
    by_design: dict[str, list[dict]] = {}
    for r in records:
        by_design.setdefault(r["variant"].split("-")[0], []).append(r)  # "sens0012" of "sens0012-printed-switching"
    verdicts = [judge_design(by_design[f"sens{d.index:04d}"], spread) for d in designs]
    return {"designs": [{"index": d.index, "factors": d.factors, "sets": d.sets} for d in designs],
            "verdicts": verdicts, "claims": analyse(verdicts, designs, reference),
            "factors": {k: {"range": list(v), "kind": "integer offset" if k in INTEGER_FACTORS else "factor (log-uniform)",
                            "source": "chosen"} for k, v in FACTORS.items()},
            "plant": "analytic", "runs": len(records), "seed": SEED}


def sensitivity_text(s: dict[str, Any] | None) -> str:
    """A claim's sensitivity in words, for the claims table."""
    if not s:
        return "n/a"
    counts = ", ".join(f"{k} {v}" for k, v in s["counts"].items())
    if not s["depends_on_the_design"]:
        return f"the same over {s['designs']} designs ({counts})"
    d = s["deciding"]
    rule = "<=" if d["flips_when"] == "low" else ">"
    where = (f"offset {rule} {d['threshold']:+.0f}" if d["parameter"] in INTEGER_FACTORS
             else f"{rule} x{d['threshold']:.3g} of the fair design's")
    weak = f", weak: {d['baseline']} by the majority alone" if d.get("weak") else ""
    return (f"**depends on the design**: {counts} of {s['designs']}; deciding: {d['parameter']} "
            f"(flips when {where}: {d['explained']}/{d['designs']} designs explained{weak})")
