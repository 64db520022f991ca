"""The one tuning procedure (nnsmc.tuning, docs/fairness.md) and the ``tuned`` designs it packages."""

from __future__ import annotations

import math
import tomllib

import pytest

from nnsmc import resolve, tuning
from nnsmc.cli import main
from nnsmc.controllers import controller_class
from nnsmc.controllers.tuned import packaged
from nnsmc.tuning import Tunable


def test_tunable_maps_the_unit_interval_onto_its_range():
    log = Tunable(0.01, 100.0, log=True)
    assert log.value(0.0) == pytest.approx(0.01) and log.value(1.0) == pytest.approx(100.0)
    assert log.value(0.5) == pytest.approx(1.0)  # the geometric middle
    count = Tunable(3, 15, integer=True)
    assert count.value(0.5) == 9.0 and count.text(9.0) == "9"
    for bad in ((1.0, 1.0), (2.0, 1.0), (0.0, 1.0, True), (1.0, math.inf)):
        with pytest.raises(ValueError):
            Tunable(*bad)


def test_a_diverged_run_costs_more_than_any_finished_one():
    finished = {"diverged": False, "iae_y": 40.0, "iae_theta": 1.0, "chattering": 100.0, "t_fail": None}
    early = {"diverged": True, "t_fail": 1.0}
    late = {"diverged": True, "t_fail": 19.0}
    assert tuning.objective_of(finished, 20.0) == 41.0 + 100.0 * tuning.CHATTER_WEIGHT
    assert tuning.objective_of(early, 20.0) > tuning.objective_of(late, 20.0) > tuning.DIVERGED_COST > 41.0


def test_the_procedure_is_deterministic_spends_its_budget_and_reports_what_it_ran():
    a = tuning.tune("iansmc", budget=tuning.POPULATION + 5, seed=3, duration=4.0)
    b = tuning.tune("iansmc", budget=tuning.POPULATION + 5, seed=3, duration=4.0)
    assert a.history == b.history and a.values == b.values
    assert a.evaluations == len(a.history) == tuning.POPULATION + 5
    space = controller_class("iansmc").TUNE
    for values, _ in a.history:
        assert set(values) == set(space)
        assert all(space[k].low <= v <= space[k].high for k, v in values.items())
    assert a.objective == min(j for _, j in a.history)
    assert tuning.evaluate("iansmc", a.values, 4.0) == a.objective  # the best is what one run of it gives
    c = tuning.tune("iansmc", budget=tuning.POPULATION, seed=4, duration=4.0)
    assert c.history[0][0] != a.history[0][0]  # the seed draws the first population


def test_the_tuned_design_is_the_packaged_values_with_sources():
    table = packaged()
    assert set(table) == {"iansmc", "nnsmc"}
    for name in table:
        cfg = resolve(controller=name, design="tuned")
        tuned = {k for k, v in cfg.gains.items() if v.source == "tuned"}
        assert tuned == set(controller_class(name).TUNE)
        for k in tuned:
            assert cfg.gains[k].value == table[name][k]
        assert table[name]["procedure"]["budget"] == tuning.BUDGET
    assert resolve(controller="iansmc", design="tuned").gains["eta"].value == 2.0  # SMC's reaching gain (FAIR)
    assert resolve(controller="iansmc").gains["eta"].value == 1.0  # the default design keeps its own


def test_the_packaged_objective_is_what_its_values_give():
    table = packaged()["iansmc"]
    values = {k: v for k, v in table.items() if k != "procedure"}
    assert tuning.evaluate("iansmc", values) == pytest.approx(table["procedure"]["objective"], rel=1e-9)
    assert table["procedure"]["objective"] <= table["procedure"]["fair_objective"]


@pytest.mark.parametrize("argv, message", [
    (["--controller", "smc-sat"], "declares nothing to tune"),
    (["--controller", "nope"], "unknown controller"),
])
def test_tune_refuses_what_it_cannot_tune_before_writing(tmp_path, capsys, argv, message):
    out = tmp_path / "t"
    assert main(["tune", *argv, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err and not out.exists()


def test_tune_refuses_a_budget_below_one_population(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["tune", "--controller", "iansmc", "--budget", "3", "--out", str(tmp_path / "t")])
    assert exc.value.code == 2


@pytest.mark.slow
@pytest.mark.parametrize("name", ["iansmc", "nnsmc"])
def test_nnsmc_tune_reproduces_the_packaged_values(tmp_path, name):
    out = tmp_path / name
    assert main(["tune", "--controller", name, "--out", str(out), "--no-progress"]) == 0
    with open(out / "tuned.toml", "rb") as fh:
        written = tomllib.load(fh)
    expected = packaged()[name]
    procedure, want = written[name].pop("procedure"), expected.pop("procedure")
    assert written[name] == expected  # the values the procedure chose
    assert procedure == {k: pytest.approx(v, rel=1e-9) if isinstance(v, float) else v for k, v in want.items()}
    assert (out / "tune.png").stat().st_size > 0
