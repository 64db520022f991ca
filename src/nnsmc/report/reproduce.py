"""``nnsmc reproduce``: every controller in every scenario of section 6, both
plants, the printed design, figures, metrics tables, claim verdicts, REPORT.md
and REPORT.html (:mod:`.html`)."""

from __future__ import annotations

import contextlib
import os
import time
from functools import partial
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import outputs
from ..config import resolve
from ..outputs import write_figure
from ..params import PLANT_PARAMS, RUN_PARAMS
from ..plant_compare import trajectory_differences
from ..surface import Surface, admissibility
from ..versions import versions
from . import claims as claims_mod
from . import figures
from . import markdown as md
from .html import write_html
from .sensitivity import N_DESIGNS, finish_family, sensitivity_text, start_family
from .runs import (ALL_CONTROLLERS, FAIR_TUNED, FAULTS, MODEL_TARGET, RunSpec, collect, execute, execute_record,
                   run_jobs, run_matrix, shared_pool, spread_specs, start_jobs)

FIGURE_PLANT = "mujoco"  # figures show the MuJoCo runs; the analytic ones are compared in a table


def _worker(args: tuple[RunSpec, str, float, int]) -> dict[str, Any]:
    spec, out, duration, seed = args
    return execute(spec, out, duration, seed)


def run_all(specs: list[RunSpec], out: Path, duration: float, workers: int, progress: bool = True,
            seed: int = 0) -> list[dict]:
    """Run every spec, in parallel processes (each owns its MuJoCo callbacks)."""
    return run_jobs(_worker, [(s, str(out), duration, seed) for s in specs], workers, progress, "reproduce")


def _pick(records: list[dict], **where: Any) -> list[dict]:
    return [r for r in records if all(r.get(k) == v for k, v in where.items())]


def figure_plan(records: list[dict], yd: float) -> list[tuple[str, str, Callable[[], Any]]]:
    """The reproduction's figures as ``(file name, caption, build)``; ``build()`` returns the Figure.

    A figure whose runs are not among ``records`` is left out (its builder would
    return ``None``).  :func:`make_figures` writes them; tests inspect them.
    """
    plan: list[tuple[str, str, Callable[[], Any]]] = []
    base = [r for r in records if r["design"] == "default" and r["variant"] == "default" and r["plant"] == FIGURE_PLANT]
    ctrl3 = [r for r in base if r["controller"] in ("smc-sat", "iansmc", "nnsmc")]

    def add(name: str, caption: str, build: Callable[[], Any], runs: list[dict]) -> None:
        if runs:
            plan.append((name, caption, build))

    for fig_y, fig_th, scen, what in (("fig04", "fig05", "none", "without perturbation"),
                                      ("fig06", "fig07", "matched", "with matched perturbations"),
                                      ("fig08", "fig09", "unmatched", "with matched and unmatched perturbations")):
        every = [r for r in ctrl3 if r["scenario"] == scen] + _pick(base, controller="smc", scenario=scen)
        # the paper's Figs. 8-9 show IANSMC alone (claim 3); every controller follows in Figs. 8c-9c
        rs = _pick(every, controller="iansmc") if scen == "unmatched" else every
        who = "IANSMC " if scen == "unmatched" else ""

        def title(text: str, alone: bool = scen == "unmatched") -> str:
            return f"IANSMC: {text}" if alone else text[0].upper() + text[1:]
        add(f"{fig_y}_position_error_{scen}.png",
            f"Fig. {int(fig_y[3:])}: {who}position error {what}; solid mass x1.2, dashed x0.8",
            partial(figures.compare_figure, rs, "y", title(f"position error y - yd {what} (MuJoCo)"),
                    "y - yd [m]", offset=yd), rs)
        add(f"{fig_y}b_position_error_{scen}_late.png",
            f"Fig. {int(fig_y[3:])}, last {figures.LATE_WINDOW:g} s in millimetres (default designs): the offsets of claims 2, 3 and 6",
            partial(figures.late_error_figure, rs, title(f"position error {what}, last {figures.LATE_WINDOW:g} s (MuJoCo)"),
                    yd), rs)
        add(f"{fig_th}_angle_{scen}.png", f"Fig. {int(fig_th[3:])}: {who}angle {what}",
            partial(figures.compare_figure, rs, "theta", title(f"angle theta {what} (MuJoCo)"), "theta [rad]"), rs)
        if rs is not every:
            add(f"{fig_y}c_position_error_{scen}_every_controller.png",
                f"Fig. {int(fig_y[3:])} with every controller (beyond the paper), last {figures.LATE_WINDOW:g} s in millimetres",
                partial(figures.late_error_figure, every,
                        f"Position error, every controller, {scen} scenario, last {figures.LATE_WINDOW:g} s (MuJoCo)", yd),
                every)
            add(f"{fig_th}c_angle_{scen}_every_controller.png", f"Fig. {int(fig_th[3:])} with every controller (beyond the paper)",
                partial(figures.compare_figure, every, "theta", f"Angle theta, every controller, {scen} scenario (MuJoCo)",
                        "theta [rad]"), every)
    for name, ctrl, scen, cap in (("fig10_force_smc_sat_none.png", "smc-sat", "none", "Fig. 10: force u of SMC with saturation, no perturbation"),
                                  ("fig10b_force_smc_sign_none.png", "smc", "none", "Fig. 10 (sign): force u of SMC with sign(S): chattering"),
                                  ("fig11_force_iansmc_none.png", "iansmc", "none", "Fig. 11: force u of IANSMC, no perturbation"),
                                  ("fig12_force_iansmc_matched.png", "iansmc", "matched", "Fig. 12: force u of IANSMC with perturbations"),
                                  # the text has no caption for Fig. 13; §6: "Figures 11, 12 and 13 show ... the
                                  # control effort for both the IANSMC and the NNSMC", so NNSMC without perturbation
                                  ("fig13_force_nnsmc_none.png", "nnsmc", "none", "Fig. 13: force u of NNSMC, no perturbation"),
                                  ("fig14_force_nnsmc_matched.png", "nnsmc", "matched", "Fig. 14: force u of NNSMC with perturbations")):
        rs = _pick(base, controller=ctrl, scenario=scen)
        add(name, cap, partial(figures.compare_figure, rs, "u", cap.split(": ", 1)[1] + " (MuJoCo)", "u [N]"), rs)
    for r in _pick(base, controller="nnsmc", scenario="matched", mass_scale=1.2)[:1]:
        add("fig14b_ueq_vs_nn.png", "Fig. 14 as §6 reads it (\"a good learning of equivalent control\"): ueq against the NN's output",
            partial(figures.overlay_figure, r, [("ueq_true", "ueq of the true plant (eq. 8 + disturbances)", "k-"),
                                                ("ueq", "ueq of the nominal model (eq. 8)", "c:"),
                                                ("ueq_nn", "ueq_NN (network output)", "g--")],
                    "NNSMC, matched, mass x1.2: equivalent control and its NN estimate (MuJoCo)", "force [N]"), [r])
        add("fig14c_ueq_vs_nn_zoom.png", "Fig. 14b, first 3 s (learning transient)",
            partial(figures.overlay_figure, r, [("ueq_true", "ueq (true plant)", "k-"), ("ueq_nn", "ueq_NN", "g--")],
                    "Fig. 14 zoom: first 3 s", "force [N]", xlim=3.0), [r])
    for scen in ("none", "matched", "unmatched"):
        rs = [r for r in base if r["scenario"] == scen and r["mass_scale"] == 1.2]
        add(f"all_controllers_{scen}.png", f"Every controller (lqr and stsmc baselines included), {scen}, mass x1.2",
            partial(figures.compare_figure, rs, "y", f"Every controller, baselines included: y - yd, {scen}, mass x1.2 (MuJoCo)",
                    "y - yd [m]", offset=yd), rs)
    rs = [r for r in base if r["scenario"] == "matched" and r["mass_scale"] == 1.2 and "S" in r["_columns"]]
    add("sliding_variable_matched.png", "S(t) of every controller, matched, mass x1.2",
        partial(figures.compare_figure, rs, "S", "Sliding variable S, matched, mass x1.2 (MuJoCo)",
                f"S {figures.SLIDING_UNIT}", xlim=10), rs)
    unit = figures.SLIDING_UNIT  # the network works in the units of S and of dS/dt
    for r in _pick(base, controller="iansmc", scenario="matched", mass_scale=1.2)[:1]:
        add("iansmc_adaptation.png", "IANSMC: network output and adaptation of W, centres m and widths sigma",
            partial(figures.multi_figure, r, [("psi_bar", f"Psi_bar {unit}"), ("w_norm", f"|W| {unit}"),
                                              ("m_mean", f"mean m_j {unit}"), ("sigma_mean", f"mean sigma_j {unit}")],
                    "IANSMC adaptation (eq. 29), matched, mass x1.2 (MuJoCo)"), [r])
    rs = [r for r in records if r["design"] == "paper" and r["plant"] == FIGURE_PLANT]
    add("paper_design_angle.png", "The paper's printed surface: the pendulum falls (run with --force)",
        partial(figures.compare_figure, rs, "theta", "The printed design (alpha1 = 2/L^2, alpha2 = 1): theta", "theta [rad]",
                legend_key=lambda r: f"{r['controller']} (fails at t = {r['metrics']['t_fail']:.3f} s)"), rs)
    rs = [r for r in records if r["variant"] == "printed-adaptation" and r["plant"] == FIGURE_PLANT][:1]
    add("iansmc_printed_adaptation.png", "IANSMC with eq. 29's printed sign",
        partial(figures.multi_figure, rs[0] if rs else None, [("theta", "theta [rad]"), ("w_norm", f"|W| {unit}"), ("u", "u [N]")],
                "IANSMC with the printed sign of eq. 29, matched, mass x1.2 (MuJoCo)"), rs)
    return plan


def make_figures(records: list[dict], out: Path, yd: float) -> list[tuple[str, str]]:
    """Write the figures of :func:`figure_plan` into ``out/figures``; return ``(file name, caption)`` pairs."""
    d = out / "figures"
    d.mkdir(parents=True, exist_ok=True)
    figs: list[tuple[str, str]] = []
    for name, caption, build in figure_plan(records, yd):
        write_figure(build(), d / name)
        figs.append((f"figures/{name}", caption))
    return figs


def plant_differences(records: list[dict]) -> list[dict]:
    """Largest |dy| and |dtheta| between the analytic and the MuJoCo run of each case."""
    by_key: dict[tuple, dict[str, dict]] = {}
    for r in records:
        key = (r["controller"], r["design"], r["variant"], r["scenario"], r["mass_scale"])
        by_key.setdefault(key, {})[r["plant"]] = r
    rows = []
    for key, pair in by_key.items():
        if set(pair) != {"analytic", "mujoco"}:
            continue
        a, m = pair["analytic"]["_data"], pair["mujoco"]["_data"]
        n = min(len(a), len(m))
        diff = trajectory_differences(a, m)  # the one comparison (nnsmc compare, crosscheck)
        rows.append({"controller": key[0], "design": key[1], "variant": key[2], "scenario": key[3], "mass_scale": key[4],
                     **{k: diff[k] for k in ("max_abs_dy", "max_abs_dtheta", "rms_dtheta")},
                     "same_outcome": pair["analytic"]["metrics"]["diverged"] == pair["mujoco"]["metrics"]["diverged"],
                     "_t": a[:n, 0], "_d": np.abs(a[:n, 3] - m[:n, 3])})
    return rows


def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    return str(v)


def metrics_tables(records: list[dict]) -> str:
    keys = ("y_err_final", "y_err_late_max", "theta_max", "settling_time_y", "iae_y", "ise_theta", "effort", "u_max",
            "chattering", "diverged", "t_fail")
    lines = []
    groups = [("default design", [r for r in records if r["design"] == "default" and r["variant"] == "default"]),
              ("variants as printed", [r for r in records if (r["variant"] != "default" or r["design"] != "default")
                                       and "fault-" not in r["variant"]]),
              ("faults", [r for r in records if "fault-" in r["variant"]])]
    for title, rs in groups:
        for scen in ("none", "matched", "unmatched"):
            sub = [r for r in rs if r["scenario"] == scen]
            if not sub:
                continue
            lines += [f"### {scen} ({title})", ""]
            lines += md.table(("run", *keys), ([r["run_id"], *(_fmt(r["metrics"][k]) for k in keys)] for r in sub))
            lines.append("")
    return "\n".join(lines)


def group_label(controller: str, design: str, variant: str) -> str:
    """``nnsmc``, ``nnsmc (tuned)``, ``nnsmc (tuned, model target)``: a table row's controller."""
    tags = [t for t in (design if design != "default" else "", variant.replace("-", " ") if variant != "default" else "") if t]
    return f"{controller} ({', '.join(tags)})" if tags else controller


def comparison_tables(records: list[dict]) -> str:
    """One table per scenario: every controller side by side (means over mass scales and plants)."""
    keys = ("y_err_late_max", "y_err_final", "theta_max", "settling_time_y", "iae_y", "effort", "u_max", "chattering")
    lines = []
    groups = [(c, "default", "default") for c in ALL_CONTROLLERS] + \
        [(c, "tuned", "default") for c in FAIR_TUNED] + [("nnsmc", "tuned", MODEL_TARGET)]
    for scen in ("none", "matched", "unmatched"):
        rows = []
        for c, design, variant in groups:
            rs = [r for r in records if r["controller"] == c and r["scenario"] == scen and r["design"] == design
                  and r["variant"] == variant]
            if not rs:
                continue
            cells = []
            for k in keys:
                vals = [r["metrics"][k] for r in rs if r["metrics"][k] is not None]
                cells.append(_fmt(sum(vals) / len(vals)) if len(vals) == len(rs) else "n/a")
            rows.append([group_label(c, design, variant), len(rs), sum(r["metrics"]["diverged"] for r in rs), *cells])
        lines += [f"### {scen}", "", *md.table(("controller", "runs", "diverged", *(f"mean {k}" for k in keys)), rows), ""]
    return "\n".join(lines)


def fault_table(records: list[dict]) -> str:
    """Each controller under each fault (analytic, matched, mass x1.2): survived and late error, or failure."""
    names = list(FAULTS)
    lines = md.table(("fault", "what"), ([n, FAULTS[n][1]] for n in names))
    lines += ["", "Cell: max |y - yd| over the second half [m] and max |theta| [rad], or the failure time.", ""]
    rows = []

    def cell(r: dict | None) -> str:
        if r is None:
            return "n/a"
        m = r["metrics"]
        if m["diverged"]:
            return f"**fails at {m['t_fail']:.2f} s**"
        return f"{_fmt(m['y_err_late_max'], 3)} / {_fmt(m['theta_max'], 3)}"

    groups = [(c, "default", "") for c in ALL_CONTROLLERS] + [("nnsmc", "tuned", MODEL_TARGET)]
    for c, design, variant in groups:
        base = variant or "default"
        prefix = f"{variant}-" if variant else ""
        row = [cell(next((r for r in records if r["controller"] == c and r["variant"] == base and r["design"] == design
                          and r["scenario"] == "matched" and r["mass_scale"] == 1.2 and r["plant"] == "analytic"), None))]
        for n in names:
            row.append(cell(next((r for r in records if r["controller"] == c and r["variant"] == f"{prefix}fault-{n}"),
                                 None)))
        if not variant or any(x != "n/a" for x in row):
            rows.append([group_label(c, design, base), *row])
    return "\n".join(lines + md.table(("controller", "no fault", *names), rows))


def parameter_table(records: list[dict]) -> str:
    from ..config import SCENARIO_PARAMS

    rows = [["plant", name, _fmt(p.default), p.source, p.doc] for name, p in PLANT_PARAMS.items()]
    rows += [["run", name, _fmt(p.default), p.source, p.doc] for name, p in RUN_PARAMS.items()]
    rows.append(["run", "x0", "(0, 0, 0.1, 0)", "paper", "initial state (section 6)"])
    rows += [["scenario", name, f"{_fmt(p.default)} (preset values in the scenarios)", p.source, p.doc]
             for name, p in SCENARIO_PARAMS.items()]
    from ..controllers import controller_class

    seen = set()
    for r in records:
        if r["variant"] != "default" or (r["controller"], r["design"]) in seen:
            continue
        seen.add((r["controller"], r["design"]))
        decl = controller_class(r["controller"]).PARAMS
        for name, v in r["params"].items():
            doc = decl[name].doc if name in decl else ""
            rows.append([f"{r['controller']} ({r['design']} design)", name, _fmt(v["value"], 6), v["source"], doc])
    return "\n".join(md.table(("group", "parameter", "value", "source", "meaning"), rows))


def claims_table(claims: list) -> list[str]:
    """The claims with their verdicts, the sub-parts that hold, margins and rules, as the lines of a GFM table."""
    def verdict(c) -> str:
        held = f" ({', '.join(c.holding)})" if c.verdict == "partly" and c.holding else ""
        other = c.numbers.get("verdict_on_default_designs")
        alt = f"; on the default designs: {other}" if other is not None and other != c.verdict else ""
        return f"**{c.verdict}**{held}{alt}"

    n = next((c.sensitivity["designs"] for c in claims if c.sensitivity), None)
    return md.table(("#", "claim", "verdict on the fair designs (sub-parts that hold)", "margin to flipping",
                     f"over {n} admissible designs" if n else "over a family of designs", "how it was judged"),
                    ([c.id, c.text, verdict(c), claims_mod.margin_text(c.margin), sensitivity_text(c.sensitivity),
                      c.rule] for c in claims))


def write_report(out: Path, records: list[dict], claims: list, figs: list[tuple[str, str]], diffs: list[dict],
                 surfaces: dict[str, dict], elapsed: float, videos: list[tuple[str, str]] | None = None,
                 video_error: str | None = None, extra_sections: list[str] | None = None) -> None:
    lines = ["# Reproduction of the paper's cart-pendulum results", "",
             f"Generated by `nnsmc reproduce` in {elapsed:.0f} s ({len(records)} runs of 20 s at dt = 1 ms; "
             f"versions {versions()}).", "",
             "## Claims", "", *claims_table(claims)]
    lines += ["", "The numbers behind each verdict are in `claims.json`; in short:", ""]
    for c in claims:
        lines.append(f"- claim {c.id}: " + "; ".join(f"{k} = {_short(v)}" for k, v in c.numbers.items()))
    lines += ["", "## The printed design", "",
              "Section 5.2 prints `alpha1 = 2/L^2`, `alpha2 = 1` (c1, c2 not given: 1, 1 chosen). `check-surface`:", ""]
    for name, v in surfaces.items():
        eig = ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in v["eigenvalues"])
        lines.append(f"- **{name}** surface: stable = {v['stable']}; zero-dynamics eigenvalues {eig}; "
                     f"singular at theta = {v['singular_theta']}; {v['reason']}.")
    lines += ["", "Runs of the printed design (forced past the check):", ""]
    lines += md.table(("run", "diverged", "t_fail [s]", "reason"),
                      ([r["run_id"], _fmt(r["metrics"]["diverged"]), _fmt(r["metrics"]["t_fail"]), r["metrics"]["reason"]]
                       for r in records if r["design"] == "paper"))
    lines += ["", "## Analytic model vs MuJoCo twin (same closed loop)", ""]
    lines += md.table(("controller", "design", "variant", "scenario", "mass", "max abs dy [m]", "max abs dtheta [rad]",
                       "rms dtheta [rad]", "same outcome"),
                      ([d["controller"], d["design"], d["variant"], d["scenario"], f"x{d['mass_scale']:g}",
                        _fmt(d["max_abs_dy"], 3), _fmt(d["max_abs_dtheta"], 3), _fmt(d["rms_dtheta"], 3),
                        _fmt(d["same_outcome"])] for d in diffs))
    sign_rows = [d for d in diffs if d["controller"] == "smc" or d["variant"] == "printed-switching"]
    sat_rows = [d for d in diffs if d not in sign_rows and d["design"] == "default" and d["max_abs_dtheta"] is not None]
    agg = lambda rows, k: max((d[k] for d in rows if d[k] is not None), default=None)  # noqa: E731
    lines += ["", f"Aggregate: largest |dtheta| over the smooth (sat) laws {_fmt(agg(sat_rows, 'max_abs_dtheta'), 3)} rad; "
              f"over the sign(S) laws {_fmt(agg(sign_rows, 'max_abs_dtheta'), 3)} rad (largest rms "
              f"{_fmt(agg(sign_rows, 'rms_dtheta'), 3)} rad).  A sign(S) law can switch differently on the two plants "
              "once S is within round-off of zero, so its differences are reported, not bounded.", "",
              "## Figures", ""]
    for f, cap in figs:
        lines += [f"### {cap}", "", f"![{cap}]({f})", ""]
    lines += ["## Every controller side by side", "",
              "Means over the two mass scales and the two plants (4 runs each); lqr and stsmc are the baselines "
              "(docs/baselines.md).", "", comparison_tables(records), "",
              "## Robustness to faults", "", "Analytic plant, matched scenario, mass x1.2, seed fixed; "
              "fault parameters are `chosen` (nnsmc.report.runs.FAULTS).", "", fault_table(records), ""]
    for section in extra_sections or []:
        lines += [section, ""]
    lines += ["## Videos", "", "`REPORT.html` shows the claims, the figures and these videos on one page.", ""]
    if video_error:
        lines += [f"Videos were not written: {video_error}", ""]
    for f, cap in videos or []:
        lines.append(f"- [{f}]({f}): {cap}")
    lines += ["", "## Parameters", "", "`paper`: printed in the paper; `chosen`: nnsmc's choice (docs/design.md says why).", "",
              parameter_table(records), "", "## Metrics of every run", "",
              "Keys: see README (Metrics).  Each run's files are in `runs/<run>/`.", "", metrics_tables(records)]
    outputs.write_atomic(out / "REPORT.md", "\n".join(lines) + "\n")


def _short(v: Any) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_short(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return _fmt(v, 3)


VIDEO_END = 8.0  # [s] the comparison videos show the first 8 s, where the controllers differ


def make_videos(out: Path, records: list[dict], workers: int) -> list[tuple[str, str]]:
    """Comparison videos of the paper's scenarios, the analytic ghost, the printed design, and the poster."""
    from .compare import compare_video
    from .video import RunRecord, VideoSettings, report_settings, write_poster

    vdir = out / "videos"
    vdir.mkdir(exist_ok=True)
    by_id = {r["run_id"]: r for r in records}

    def run(run_id: str) -> RunRecord:
        """The run's record from its files, its rows from memory (the ones its trajectory.csv was written from)."""
        r = by_id[run_id]
        return RunRecord.from_dir(out / "runs" / run_id, trajectory=(r["_columns"], r["_data"]))

    made: list[tuple[str, str]] = []
    for scen in ("none", "matched", "unmatched"):
        runs = [run(f"{c}-{scen}-m1.2-mujoco") for c in ("smc-sat", "iansmc", "nnsmc")]
        compare_video(runs, vdir / f"compare_{scen}.mp4", report_settings(len(runs), end=VIDEO_END, workers=workers))
        made.append((f"videos/compare_{scen}.mp4", f"SMC-sat, IANSMC and NNSMC side by side, {scen}, mass x1.2 (MuJoCo), first {VIDEO_END:g} s"))
    compare_video([run("iansmc-matched-m1.2-mujoco"), run("iansmc-matched-m1.2-analytic")], vdir / "ghost_iansmc_matched.mp4",
                  report_settings(1, end=VIDEO_END, workers=workers), ghost=True)
    made.append(("videos/ghost_iansmc_matched.mp4", "IANSMC, matched: the analytic run as a translucent ghost over the MuJoCo run"))
    compare_video([run("smc-sat-paper-none-m1.2-mujoco")], vdir / "paper_design.mp4",
                  report_settings(1, end=1.0, workers=workers))
    made.append(("videos/paper_design.mp4", "The printed design: the pendulum falls"))
    write_poster(run("iansmc-matched-m1.2-mujoco"), out / "poster.png",
                 times=[0.0, 0.6, 1.5, 6.0], settings=VideoSettings(width=480, height=360, samples=4))
    made.append(("poster.png", "Poster: IANSMC in the matched scenario at t = 0, 0.6, 1.5 and 6 s (MuJoCo)"))
    return made


def reproduce(out: str | Path = "renders/paper", workers: int | None = None, duration: float = 20.0,
              progress: bool = True, specs: list[RunSpec] | None = None, overwrite: bool = False,
              videos: bool = True, seed: int = 0, robustness: bool = True,
              family: tuple[str, ...] | None = None, sensitivity: int = N_DESIGNS) -> dict[str, Any]:
    """Run the whole reproduction and write its files into ``out``.

    ``family``: the systems of the family section (default every one, :data:`nnsmc.systems.SYSTEMS`).
    ``sensitivity``: the number of admissible designs each verdict is judged again on
    (:mod:`nnsmc.report.sensitivity`; 0 leaves it out).
    Returns the run records (without trajectories), the claims, the elapsed time,
    the figures, the videos and ``video_error`` (why videos are missing, or None).
    """
    t0 = time.perf_counter()
    out = outputs.prepare_dir(out, overwrite=overwrite)
    workers = workers or min(2, os.cpu_count() or 1)
    with shared_pool(workers):  # one set of worker processes for every stage
        return _reproduce(out, t0, workers, duration, progress, specs or run_matrix(), videos, seed, robustness,
                          family, sensitivity)


def _reproduce(out: Path, t0: float, workers: int, duration: float, progress: bool, specs: list[RunSpec],
               videos: bool, seed: int, robustness: bool, family: tuple[str, ...] | None,
               sensitivity: int) -> dict[str, Any]:
    from ..errors import RenderError
    from .video import shared_render_pool

    records = run_all(specs, out, duration, workers, progress, seed)
    yd = resolve().run["yd"].value
    # Started now, run by the workers while this process draws the figures: the fair designs on
    # randomised plants (the resolution of ties, claims 2, 3, 6) and the sensitivity family.
    spread_runs = spread_specs()
    spread_results = start_jobs(execute_record, [(s, duration, seed) for s in spread_runs], workers, chunksize=4)
    if sensitivity:
        designs, n_family, family_results = start_family(sensitivity, workers, duration, seed)
    sections = []
    if robustness:  # beyond the paper: the swing-up, unmodelled dynamics of the MuJoCo plant, the family
        from . import family as family_mod, friction, swingup

        sections = [partial(swingup.swingup_section, runs=swingup.start_runs(out, workers)),
                    partial(friction.friction_section, runs=friction.start_runs(out, workers)),
                    partial(family_mod.family_section, systems_=family,
                            runs=family_mod.start_runs(systems_=family, workers=workers))]
    figs = make_figures(records, out, yd)
    spread = collect(spread_results, len(spread_runs), progress, "spread")
    claims = claims_mod.judge(records, spread)
    if sensitivity:
        sens = finish_family(designs, collect(family_results, n_family, progress, "sensitivity"),
                             [c.verdict for c in claims], spread)
        for c, s in zip(claims, sens["claims"]):
            c.sensitivity = s
        outputs.write_json(out / "sensitivity.json", sens)
        figures.sensitivity_strip(out / "figures" / "sensitivity.png", claims, sens)
        figs.append(("figures/sensitivity.png", f"Each claim's verdict over {len(sens['designs'])} admissible designs "
                                                "and tunings (analytic plant), with its deciding parameter"))
    diffs = plant_differences(records)
    pairs = [(f"{d['controller']} {d['scenario']} x{d['mass_scale']:g}", d["_t"], d["_d"]) for d in diffs
             if d["design"] == "default" and d["variant"] == "default" and d["mass_scale"] == 1.2]
    figures.plant_difference(out / "figures" / "plant_difference.png", pairs)
    figs.append(("figures/plant_difference.png", "Analytic vs MuJoCo: |dtheta| along the same closed-loop runs"))
    nominal = resolve().nominal_params()
    surfaces = {}
    for design in ("default", "paper"):
        g = resolve(controller="smc", design=design).controller_params()
        surfaces[design] = admissibility(Surface.from_params(g), nominal)
    extra: list[str] = []
    section_videos: list[tuple[str, str]] = []
    made: list[tuple[str, str]] = []
    video_error = None
    # one set of render workers for every video of the report (a worker costs ~0.9 s to start)
    with shared_render_pool(workers) if videos else contextlib.nullcontext():
        if robustness:
            texts, robustness_figs = robustness_sections(out, workers, seed, progress)
            extra += texts
            figs += robustness_figs
        for section in sections:
            text, files = section(out, workers, videos=videos)
            extra.append(text)
            figs.extend((f, c) for f, c in files if f.endswith(".png"))
            section_videos.extend((f, c) for f, c in files if not f.endswith(".png"))
        if videos:
            try:
                made = make_videos(out, records, workers)
            except RenderError as exc:
                video_error = str(exc)
    public = [{k: v for k, v in r.items() if not k.startswith("_")} for r in records]
    outputs.write_json(out / "metrics.json", public)
    outputs.write_json(out / "claims.json", [c.as_json() for c in claims])
    outputs.write_json(out / "plant_differences.json", [{k: v for k, v in d.items() if not k.startswith("_")} for d in diffs])
    outputs.write_atomic(out / "metrics.md", "# Metrics of every run\n\n" + metrics_tables(records) + "\n")
    elapsed = time.perf_counter() - t0
    write_report(out, records, claims, figs, diffs, surfaces, elapsed, made + section_videos, video_error, extra)
    write_html(out, [c.as_json() for c in claims], figs, made + section_videos, video_error=video_error,
               intro=f"Generated by nnsmc reproduce in {elapsed:.0f} s ({len(records)} runs; versions {versions()}).")
    return {"records": public, "claims": [c.as_json() for c in claims], "elapsed_s": elapsed, "figures": figs,
            "videos": made + section_videos, "video_error": video_error}


def robustness_sections(out: Path, workers: int, seed: int, progress: bool) -> tuple[list[str], list[tuple[str, str]]]:
    """The Monte Carlo robustness section (nnsmc.sweep), if that package is installed, and its figures
    as ``(file relative to out, caption)``."""
    try:
        from ..sweep.robustness import robustness_section
    except ImportError:
        return [], []
    text, paths = robustness_section(out, seed=seed, workers=workers, progress=progress)
    captions = {"robustness_success.png": "Robustness: success rate of each controller over randomised plants "
                                          "(Wilson 95 %)",
                "robustness_metrics.png": "Robustness: metric distributions over randomised plants"}
    figs = [(Path(p).relative_to(out).as_posix(), captions.get(Path(p).name, Path(p).stem)) for p in paths]
    return [text], figs
