"""One tuning procedure for every controller's adaptive part (docs/fairness.md).

A controller declares what may be tuned (``TUNE``: name -> :class:`Tunable` range) and the
values that give it the same reaching authority as SMC before any tuning (``FAIR``).  The
procedure is the same for all, with the same budget:

* objective :data:`OBJECTIVE`: the mean over three *tuning plants* (the nominal plant with
  its masses scaled by 0.9, 1.0 and 1.1; scenario ``none``; the paper's start; 20 s) of
  ``IAE_y + IAE_theta + 0.01 s x chattering`` (a diverged run costs ``1000 (2 - t_fail / T)``).
  None of them is a plant or a scenario that a claim is judged in (20 % mass error, the
  paper's disturbances); the chattering term and the neighbouring masses keep a search for
  fast reaching from buying it with forces of 10^6 N that fail at the first mass error (the
  first version of this procedure, on the nominal plant alone, did exactly that);
* scipy's ``differential_evolution`` over the unit cube (log-scaled where a range spans
  decades), a Latin-hypercube first population of :data:`POPULATION` seeded by ``seed``,
  no polishing, stopped after ``budget`` objective evaluations.

The values it found are packaged in ``controllers/tuned.toml`` and become each controller's
``tuned`` design (source ``tuned``); ``nnsmc tune --controller NAME`` reruns the procedure
and writes the same values (tests/test_tuning.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .controllers.tuned import Tunable
from .errors import InputError

TUNING_MASS_SCALES = (0.9, 1.0, 1.1)  # chosen: near the nominal plant, not the judged 1.2
CHATTER_WEIGHT = 0.01  # chosen [s]: SMC-sat's 28 N/s adds 0.28 to its 3.0
OBJECTIVE = ("mean over mass_scale 0.9, 1.0, 1.1 (scenario none, x0 = (0, 0, 0.1, 0), 20 s) of "
             "iae_y + iae_theta + 0.01 s * chattering")
POPULATION = 15  # chosen: scipy's default population multiplier, here the whole population
BUDGET = 150  # chosen: objective evaluations per controller (450 runs, under a minute here)
DIVERGED_COST = 1000.0


@dataclass
class TuneResult:
    controller: str
    values: dict[str, float]
    objective: float
    fair_objective: float  # the FAIR design with the controller's default adaptive values
    evaluations: int
    budget: int
    seed: int
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)

    def as_json(self) -> dict[str, Any]:
        return {"controller": self.controller, "values": self.values, "objective": self.objective,
                "fair_objective": self.fair_objective, "evaluations": self.evaluations,
                "budget": self.budget, "seed": self.seed, "population": POPULATION,
                "objective_definition": OBJECTIVE,
                "history": [{"values": v, "objective": j} for v, j in self.history]}


def tunables(cls: type) -> dict[str, Tunable]:
    """The ``TUNE`` declaration of a controller class, refused when it has none."""
    tune = dict(getattr(cls, "TUNE", {}) or {})
    if not tune:
        raise InputError(f"controller {cls.name!r} declares nothing to tune (no TUNE); "
                         f"tunable: {', '.join(tunable_controllers()) or 'none'}")
    unknown = [k for k in tune if k not in cls.PARAMS]
    if unknown:
        raise InputError(f"controller {cls.name!r}: TUNE names unknown parameters {unknown}")
    return tune


def tunable_controllers() -> list[str]:
    from .controllers.registry import all_controllers

    return [n for n, c in all_controllers().items() if getattr(c, "TUNE", None)]


def objective_of(metrics: dict[str, Any], duration: float) -> float:
    """The tuning objective of one run's metrics (:data:`OBJECTIVE`)."""
    if metrics["diverged"]:
        return DIVERGED_COST * (2.0 - float(metrics["t_fail"] or 0.0) / duration)
    return float(metrics["iae_y"] + metrics["iae_theta"] + CHATTER_WEIGHT * metrics["chattering"])


def _base_sets(cls: type) -> dict[str, str]:
    return {k: repr(v) for k, (v, _) in dict(getattr(cls, "FAIR", {})).items()}


def evaluate(controller: str, values: dict[str, float], duration: float = 20.0) -> float:
    """The objective of ``controller`` with its FAIR values and ``values``: its runs on the tuning plants."""
    from .config import resolve
    from .controllers import controller_class
    from .runner import run

    cls = controller_class(controller)
    space = dict(getattr(cls, "TUNE", {}) or {})
    sets = {**_base_sets(cls), **{k: (space[k].text(v) if k in space else repr(float(v))) for k, v in values.items()}}
    costs = []
    for scale in TUNING_MASS_SCALES:
        cfg = resolve(controller=controller, plant="analytic", scenario="none", design="default",
                      run_values={"duration": repr(float(duration)), "mass_scale": repr(scale)}, sets=sets)
        costs.append(objective_of(run(cfg).metrics, duration))
    return float(sum(costs) / len(costs))


def tune(controller: str, budget: int = BUDGET, seed: int = 0, duration: float = 20.0,
         progress: Callable[[int, float], None] | None = None) -> TuneResult:
    """Run the tuning procedure of this module for ``controller``.

    Parameters
    ----------
    controller : str
        A registered controller whose class declares ``TUNE``.
    budget : int
        Objective evaluations (at least the first population, :data:`POPULATION`).
    seed : int
        Seeds the first population and differential evolution's own draws.
    progress : callable, optional
        Called as ``progress(evaluations, best_objective)`` after each evaluation.
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    from .controllers import controller_class

    cls = controller_class(controller)
    space = tunables(cls)
    if budget < POPULATION:
        raise InputError(f"budget = {budget} is too small: the first population alone takes {POPULATION} runs")
    names = list(space)
    history: list[tuple[dict[str, float], float]] = []

    def values_at(unit: np.ndarray) -> dict[str, float]:
        return {n: space[n].value(float(min(max(u, 0.0), 1.0))) for n, u in zip(names, unit)}

    class _Spent(Exception):
        pass

    def cost(unit: np.ndarray) -> float:
        if len(history) >= budget:
            raise _Spent
        vals = values_at(unit)
        j = evaluate(controller, vals, duration)
        history.append((vals, j))
        if progress is not None:
            progress(len(history), min(h[1] for h in history))
        return j

    first = qmc.LatinHypercube(d=len(names), rng=np.random.default_rng(seed)).random(POPULATION)
    generations = -(-(budget - POPULATION) // POPULATION)  # enough to spend the budget; cost() stops at it
    try:
        differential_evolution(cost, [(0.0, 1.0)] * len(names), init=first, maxiter=generations,
                               rng=np.random.default_rng(seed), polish=False, tol=0.0, atol=0.0)
    except _Spent:
        pass
    best_values, best = min(history, key=lambda h: h[1])
    defaults = {n: float(cls.PARAMS[n].default) for n in names}
    return TuneResult(controller=controller, values=best_values, objective=best,
                      fair_objective=evaluate(controller, defaults, duration), evaluations=len(history),
                      budget=budget, seed=seed, history=history)


def toml_text(results: list[TuneResult]) -> str:
    """The ``tuned.toml`` text of ``results``: one table per controller, its values and procedure."""
    lines = ["# Written by `nnsmc tune` (src/nnsmc/tuning.py, docs/fairness.md); regenerate, do not edit.", ""]
    for r in results:
        lines.append(f"[{r.controller}]")
        lines += [f"{k} = {int(v) if float(v).is_integer() and abs(v) < 2**53 and _is_int(r.controller, k) else v!r}"
                  for k, v in r.values.items()]
        lines += ["", f"[{r.controller}.procedure]", f"budget = {r.budget}", f"seed = {r.seed}",
                  f"evaluations = {r.evaluations}", f"objective = {r.objective!r}",
                  f"fair_objective = {r.fair_objective!r}", f'definition = "{OBJECTIVE}"', ""]
    return "\n".join(lines)


def _is_int(controller: str, name: str) -> bool:
    from .controllers import controller_class

    return controller_class(controller).PARAMS[name].kind == "int"
