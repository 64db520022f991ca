"""Every Markdown table nnsmc writes is valid GFM, and its figures are readable (issue 15, item 6).

Tables: each is parsed with a GFM-aware split (an escaped ``\\|`` is not a
separator) and every row must have as many cells as its header; cells that
hold ``|y - yd|``, ``|theta|`` or a failure reason read back whole.  Figures
are inspected as matplotlib Figure objects before they are written: distinct
(colour, style) per series, a unit in brackets on every axis, plain tick labels
on narrow ranges, and Wilson intervals with counts on per-bin success curves.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.container import ErrorbarContainer

from nnsmc.report import figures
from nnsmc.report import markdown as md

UNIT = re.compile(r"\[[^\]]+\]")


# --- an independent GFM reader -------------------------------------------------------------
def gfm_cells(line: str) -> list[str]:
    """Cells of a GFM table row as GitHub splits them: on every ``|`` not preceded by a backslash."""
    text = line.strip()
    if text.startswith("|"):
        text = text[1:]
    if text.endswith("|") and not text.endswith("\\|"):
        text = text[:-1]
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", text)]


def gfm_tables(text: str) -> list[list[list[str]]]:
    """Every table of ``text`` (a header row followed by a ``|---|`` row) as rows of cells."""
    lines, found, i = text.splitlines(), [], 0
    while i < len(lines) - 1:
        if lines[i].startswith("|") and re.fullmatch(r"\|?(\s*:?-+:?\s*\|)+\s*:?-*:?\s*", lines[i + 1].strip()):
            rows = [gfm_cells(lines[i])]
            i += 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(gfm_cells(lines[i]))
                i += 1
            found.append(rows)
        else:
            i += 1
    return found


def assert_valid_tables(text: str, at_least: int = 1) -> list[list[list[str]]]:
    found = gfm_tables(text)
    assert len(found) >= at_least, f"expected {at_least} tables, found {len(found)}"
    for t in found:
        for r in t[1:]:
            assert len(r) == len(t[0]), f"row of {len(r)} cells under a header of {len(t[0])}: {r} / {t[0]}"
    return found


def cells_of(tables: list[list[list[str]]], first_header: str) -> list[list[str]]:
    return [r for t in tables if t[0][0] == first_header for r in t[1:]]


# --- the helper itself ----------------------------------------------------------------------
def test_table_escapes_pipes_and_reads_back():
    tricky = ["|y - yd| <= 0.05 m", "a \\| b", "two\nlines", "\\\\|x|"]
    lines = md.table(("# [-]", "text"), [[i, t] for i, t in enumerate(tricky)])
    (t,) = gfm_tables("\n".join(lines))
    assert all(len(r) == 2 for r in t)
    assert [r[1] for r in t[1:3]] == ["|y - yd| <= 0.05 m", "a | b"]
    assert t[3][1] == "two lines"  # a row is one line
    assert md.split_row(lines[2]) == gfm_cells(lines[2])
    with pytest.raises(ValueError, match="3 cells for 2 columns"):
        md.table(("a", "b"), [[1, 2, 3]])


# --- the reproduction's tables and figures, from a few short real runs -------------------------
@pytest.fixture(scope="module")
def records(tmp_path_factory):
    from nnsmc.report.reproduce import run_all
    from nnsmc.report.runs import RunSpec

    specs = [RunSpec("smc-sat", "analytic", "matched", 1.2), RunSpec("smc-sat", "mujoco", "matched", 1.2),
             RunSpec("iansmc", "mujoco", "matched", 1.2),
             RunSpec("smc-sat", "mujoco", "none", 1.2, design="paper")]  # falls: reason "|theta| = ... exceeds ..."
    return run_all(specs, tmp_path_factory.mktemp("runs"), duration=1.0, workers=1, progress=False)


def test_reproduction_report_tables_are_valid_gfm(records, tmp_path):
    from nnsmc.report import claims as claims_mod
    from nnsmc.report.reproduce import metrics_tables, plant_differences, write_report

    claims = claims_mod.judge(records)
    write_report(tmp_path, records, claims, [], plant_differences(records), {}, 1.0)
    text = (tmp_path / "REPORT.md").read_text()
    found = assert_valid_tables(text, at_least=8)
    rows = cells_of(found, "#")
    assert [r[0] for r in rows] == ["1", "2", "3", "4", "5", "6"]
    assert "|y - yd| <= 0.05 m" in rows[0][5]  # claim 1's rule, whole (after its margin and sensitivity)
    assert rows[0][4] == "n/a"  # no family of designs was run
    paper = cells_of(found, "run")[0]
    assert paper[0] == "smc-sat-paper-none-m1.2-mujoco" and paper[3].startswith("|theta| = ")
    params = {r[1]: r for r in cells_of(found, "group")}
    assert params["theta_limit"][4].startswith("|theta| [rad]")
    assert_valid_tables(metrics_tables(records), at_least=2)


def test_report_sections_tables_are_valid_gfm(tmp_path):
    """The swing-up and unmodelled-dynamics sections, their runs replaced by records of the same form."""
    from nnsmc.report import friction, swingup

    t = np.linspace(0.0, 1.0, 11)
    sig = {"t": t, "y": t, "theta": 0.1 * t, "u": 5 * t, "energy": t, "contact_force": t, "n_contacts": 0 * t}
    metrics = {"diverged": True, "t_upright": None, "t_catch": 0.5, "y_err_final": 1.0, "u_max": 50.0,
               "reason": "|theta| = 1.6 rad exceeds theta_limit = 1.571 rad"}
    fake = [{"catch": c, "plant": p, "metrics": metrics, "y_abs_max": 1.0, "rail": 3.0, "mgl": 5.3, "_signals": sig}
            for c in swingup.CATCHERS for p in swingup.PLANTS]
    text, _ = swingup.swingup_section(tmp_path, videos=False, runs=lambda: fake)
    rows = cells_of(assert_valid_tables(text), "catch")
    assert len(rows) == 12 and rows[0][7] == "fails: |theta| = 1.6 rad exceeds theta_limit = 1.571 rad"

    def study(c, name, grid):
        pts = [{"value": v, "dy": 1e-3 * v, "dtheta": 1e-3, "passed": v < 5} for v in grid + (8.0,)]
        return {"controller": c, "name": name, "max_ok": 4.0, "first_fail": 8.0, "points": pts, "not_monotone": []}

    results = [study(c, n, g) for c in friction.CONTROLLERS for n, g in (("rail_friction", friction.FRICTION_GRID),
                                                                         ("hinge_damping", friction.DAMPING_GRID))]
    results.append({"dir": str(tmp_path), "reason": None, "_signals": sig,
                    "metrics": {"end_stop_contact_time": 0.5, "contact_force_max": 10.0}})
    text, _ = friction.friction_section(tmp_path, videos=False, runs=lambda: results)
    assert len(cells_of(assert_valid_tables(text, at_least=2), "controller")) == 12


def test_crosscheck_markdown_is_valid_gfm():
    from nnsmc.crosscheck import markdown

    traj = {"case": "sine | 5 N", "controller": "sine", "scenario": "none", "mass_scale": 1.0,
            "integrators": {"analytic": "rk4", "mujoco": "rk4"}, "max_abs_dy": 1e-9, "max_abs_dtheta": 1e-9,
            "max_abs_du": 0.0, "within_tolerance": True}
    report = {"trajectories": [traj], "integrators": [], "closed_loop": [], "passed": True,
              "dynamics": {"mass |x1.2|": {"n_states": 3, "mass_matrix_max_rel_err": 0.0, "qacc_max_rel_err": 0.0}}}
    found = assert_valid_tables(markdown(report), at_least=2)
    assert cells_of(found, "case")[0][0] == "sine | 5 N"
    assert cells_of(found, "parameters")[0][0] == "mass |x1.2|"


# --- figures -------------------------------------------------------------------------------------
def _series(ax) -> list[tuple[tuple[float, ...], str]]:
    return [(to_rgba(line.get_color()), line.get_linestyle()) for line in ax.get_lines() if line.get_label()[:1] != "_"]


NUMBER = re.compile(r"[-−]?[0-9.]+(e[-+]?[0-9]+)?")


def _category(axis) -> bool:
    """An axis of names (bar and box plots of controllers), not of numbers (mathtext labels are numbers)."""
    texts = [t.get_text() for t in axis.get_ticklabels()]
    return any(t and "$" not in t and not NUMBER.fullmatch(t) for t in texts)


def assert_readable(fig) -> None:
    """A unit on every axis (a shared or category axis excepted) and plain tick labels, no offset text."""
    fig.canvas.draw()
    for ax in fig.axes:
        for name in ("x", "y"):
            axis = getattr(ax, f"{name}axis")
            if _category(axis):
                continue  # controller names
            shared = getattr(ax, f"get_shared_{name}_axes")().get_siblings(ax)
            labels = [getattr(a, f"get_{name}label")() for a in shared]
            assert any(UNIT.search(lab) for lab in labels), f"{name} axis without a unit: {labels} ({ax.get_title()!r})"
            ticks = [t.get_text() for t in axis.get_ticklabels()] + [t.get_text() for t in axis.get_ticklabels(minor=True)]
            for text in ticks:
                assert "$" not in text and "×" not in text and "10^" not in text, (text, ax.get_title())
            major = [t.get_text() for t in axis.get_ticklabels() if t.get_text()]
            assert len(set(major)) == len(major), (major, ax.get_title())  # ticks told apart
            assert axis.get_offset_text().get_text() == "", (axis.get_offset_text().get_text(), ax.get_title())


def test_reproduction_figures_have_units_plain_ticks_and_distinct_series(records):
    from nnsmc.report.reproduce import figure_plan

    plan = figure_plan(records, yd=2.0)
    names = {name for name, _, _ in plan}
    assert {"fig06_position_error_matched.png", "sliding_variable_matched.png", "iansmc_adaptation.png",
            "paper_design_angle.png"} <= names
    for name, _, build in plan:
        fig = build()
        assert_readable(fig)
        for ax in fig.axes:
            styles = _series(ax)
            assert len(set(styles)) == len(styles), name


def test_many_series_get_distinct_colour_and_style():
    t = np.linspace(0, 1, 5)
    pairs = [(f"run {i}", t, np.full(5, 10.0 ** -i)) for i in range(18)]  # as plant_difference.png: 18 runs
    fig = figures.plant_difference_figure(pairs)
    styles = _series(fig.axes[0])
    assert len(styles) == 18 and len(set(styles)) == 18
    assert_readable(fig)
    # runs that share a controller and a mass scale (here: both plants) fall back to the cycle as well
    rec = {"controller": "smc", "mass_scale": 1.2, "_extra": {}, "_columns": ("t", "y"), "_data": np.c_[t, t]}
    fig = figures.compare_figure([rec, dict(rec)], "y", "two runs", "y [m]")
    assert len(set(_series(fig.axes[0]))) == 2
    assert len(set(figures.series_styles(40))) == 40


def test_narrow_log_range_gets_plain_ticks():
    fig, ax = figures.plt.subplots()
    values = [0.0205, 0.021, 0.0213, 0.0215]
    ax.plot([0, 1, 2, 3], values)
    assert not figures.scale_axis(ax, values)  # less than a decade: linear
    ax.set_xlabel("x [-]")
    ax.set_ylabel("v [m]")
    assert_readable(figures.tidy(fig))
    fig, ax = figures.plt.subplots()
    ax.semilogy([0, 1], [0.02, 0.04])  # a log axis kept on a narrow range still gets plain labels
    ax.set_xlabel("x [-]")
    ax.set_ylabel("v [m]")
    assert_readable(figures.tidy(fig))
    labels = [t.get_text() for t in ax.yaxis.get_ticklabels(minor=True) if t.get_text()]
    assert labels and all(re.fullmatch(r"[0-9.e+-]+", s) for s in labels)
    # tiny values, and a value constant to round-off (IANSMC's widths): plain, distinct labels
    fig, (a, b) = figures.plt.subplots(2, 1)
    a.plot([0, 1, 2], [0.0, 1e-10, 4e-10])
    b.plot([0, 1, 2], [0.5, 0.5 + 1e-10, 0.5 + 4e-10])
    for ax in (a, b):
        ax.set_xlabel("t [s]")
        ax.set_ylabel("v [a.u.]")
    assert_readable(figures.tidy(fig))
    assert {t.get_text() for t in a.get_yticklabels()} >= {"0", "1e-10", "2e-10"}
    assert b.get_ylim()[1] - b.get_ylim()[0] >= 4e-5 and "0.5" in {t.get_text() for t in b.get_yticklabels()}


# --- the sweep report: its tables (outcome column) and figures ---------------------------------------
SWEEP = """
n = 6
seed = 1
controllers = ["smc-sat", "lqr"]
scenario = "matched"
duration = 0.5
theta_limit = 0.11
[randomize]
M = { dist = "uniform", low = 16.0, high = 24.0 }
"""


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    from nnsmc.sweep.executors import run_sweep
    from nnsmc.sweep.spec import load_spec

    d = tmp_path_factory.mktemp("sweep")
    (d / "spec.toml").write_text(SWEEP)
    # theta_limit = 0.11 rad: smc-sat's runs fail with "diverged: |theta| = ... exceeds theta_limit", lqr's do not
    run_sweep(load_spec(d / "spec.toml"), d / "out", workers=1, progress=False)
    return d / "out"


def test_sweep_report_tables_are_valid_gfm(sweep_dir):
    from nnsmc.sweep.report import write_report

    write_report(sweep_dir)
    found = assert_valid_tables((sweep_dir / "REPORT.md").read_text(), at_least=3)
    outcomes = [r[-1] for r in cells_of(found, "index")]
    assert len(outcomes) == 10 and any(o.startswith("diverged: |theta| = ") for o in outcomes)
    assert len(cells_of(found, "controller")) == 2


def test_sweep_figures_have_units_intervals_and_counts(sweep_dir):
    from nnsmc.sweep.report import PARAM_UNITS, bin_success, metrics_figure, parameter_figure, summary_table, \
        success_figure, wilson
    from nnsmc.sweep.spec import SWEEP_PARAMS, build_spec
    from nnsmc.sweep.store import read_results

    assert set(PARAM_UNITS) == set(SWEEP_PARAMS)
    df, manifest = read_results(sweep_dir)
    spec = build_spec(manifest["spec"])
    for fig in (success_figure(summary_table(df, spec), "t"), metrics_figure(df, spec), parameter_figure(df, spec, "M")):
        assert_readable(fig)
    fig = parameter_figure(df, spec, "M", bins=3)
    a1 = fig.axes[0]
    assert a1.get_xlabel() == "M [kg]"
    bars = [c for c in a1.containers if isinstance(c, ErrorbarContainer)]
    assert len(bars) == 2  # one per controller
    sub = df[df.controller == "lqr"]
    uniq = np.unique(df.M.to_numpy(dtype=float))
    centres, k, n = bin_success(sub.M.to_numpy(dtype=float), sub.success.to_numpy(dtype=bool), uniq, 3)
    assert n.sum() == 6
    # the interval drawn for each bin is the Wilson interval of its count
    segs = bars[1].lines[2][0].get_segments()
    for seg, kk, nn in zip(segs, k[n > 0], n[n > 0]):
        lo, hi = wilson(int(kk), int(nn))
        assert sorted(seg[:, 1]) == pytest.approx([100 * lo, 100 * hi])
    texts = {t.get_text() for t in a1.texts}
    assert {f"{kk}/{nn}" for kk, nn in zip(k[n > 0], n[n > 0])} <= texts
    assert not math.isnan(centres[0])


@pytest.mark.slow
def test_robustness_section_table_is_valid_gfm(tmp_path):
    from nnsmc.sweep.robustness import robustness_section

    text, _ = robustness_section(tmp_path, n=2, workers=1)
    rows = cells_of(assert_valid_tables(text), "controller")
    assert [r[0] for r in rows] == ["smc", "smc-sat", "iansmc", "nnsmc", "lqr", "stsmc"]
