"""The report's section on unmodelled dynamics: rail friction, hinge damping and end stops (MuJoCo only).

Per controller (smc, smc-sat, iansmc, nnsmc, lqr, stsmc; scenario none, mass
scale 1 so that the unmodelled term is the only error, dt = 1 ms, 15 s: every
controller settles within 6 s without friction, so the last quarter,
11.25-15 s, judges the steady state as the 20 s runs of the reproduction do):

* the largest tolerated **rail friction** (``rail_friction``, Coulomb, [N]) and
  **hinge damping** (``hinge_damping``, [N m s/rad]), found by a coarse
  bisection on ``[0, FRICTION_HI]`` and ``[0, DAMPING_HI]``
  (``BISECTION_STEPS`` halvings after checking that the upper end fails; zero
  friction is the reproduction's own case and is not run again).  The report
  gives the largest value that passed and the first that failed.  A run
  *passes* the default convergence criterion (:func:`converged`, as in
  tests/test_controllers.py): not diverged, ``|y − yd| ≤ 0.05 m`` over the
  last quarter of the run and ``|θ| ≤ 0.5 rad`` throughout.  Bisection assumes
  that failure is monotone in the friction (or damping); the small values of
  the grid below are a check on that;
* **where the analytic prediction stops holding**: the same controller on the
  analytic plant (which has neither) against MuJoCo at every value tried
  (``FRICTION_GRID``, ``DAMPING_GRID`` and the bisection's):
  ``max |Δy|`` and ``max |Δθ|`` over the run; the prediction *holds* while
  ``max |Δy| ≤ 1 cm`` and ``max |Δθ| ≤ 0.01 rad``;
* one **end-stop** run: smc-sat with stops at ``|y| = 1.5 m`` (its target is
  at 2 m behind the stop), whose trajectory holds the contact force; its
  figure and video show the hit.

About 100 runs of 15 s (12 tasks of 8 runs, 2 processes).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..outputs import write_figure
from . import markdown as md
from .runs import pool_map_async

CONTROLLERS = ("smc", "smc-sat", "iansmc", "nnsmc", "lqr", "stsmc")
DURATION = 15.0
FRICTION_HI = 512.0  # [N]: 2.4 g x (M+m), several times the largest force the controllers use without friction
DAMPING_HI = 4.0  # [N m s/rad]: time constant I/c = 0.04 s for the paper's I = m L² = 0.162 kg m²
BISECTION_STEPS = 4  # brackets of 32 N and 0.25 N m s
FRICTION_GRID = (0.1, 1.0, 10.0)
DAMPING_GRID = (0.001, 0.01, 0.1)
HOLD_DY = 0.01  # [m] the analytic prediction holds while max |Δy| <= 1 cm ...
HOLD_DTH = 0.01  # [rad] ... and max |Δθ| <= 0.01 rad
END_STOPS = 1.5  # [m] the end-stop demonstration
END_STOP_CONTROLLER = "smc-sat"
Y_TOL, THETA_TOL = 0.05, 0.5  # the convergence criterion


def converged(result: Any, yd: float = 2.0) -> bool:
    """The default convergence criterion: not diverged, |y − yd| ≤ 5 cm over the last quarter, |θ| ≤ 0.5 rad."""
    if result.diverged:
        return False
    t, y, th = result.t, result.x[:, 0], result.x[:, 2]
    late = t >= 0.75 * t[-1]
    return bool(np.all(np.abs(y[late] - yd) <= Y_TOL) and np.all(np.abs(th) <= THETA_TOL))


def _run(controller: str, plant: str = "mujoco", duration: float = DURATION, **sets: Any) -> Any:
    from ..config import resolve
    from ..runner import run

    cfg = resolve(plant=plant, controller=controller, run_values={"duration": duration},
                  sets={k: repr(float(v)) for k, v in sets.items()})
    return run(cfg)


def _departure(ref: Any, res: Any) -> tuple[float, float]:
    """``(max |Δy|, max |Δθ|)`` between two runs over their common finite rows."""
    n = min(len(ref.data), len(res.data))
    a, b = ref.x[:n], res.x[:n]
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if not ok.any():
        return math.nan, math.nan
    return float(np.max(np.abs(a[ok, 0] - b[ok, 0]))), float(np.max(np.abs(a[ok, 2] - b[ok, 2])))


def _study(controller: str, name: str, hi: float, grid: tuple[float, ...]) -> dict[str, Any]:
    """The analytic reference, the small values of ``grid`` and a bisection on [0, hi] for ``name``.

    Every MuJoCo run is judged by :func:`converged` and compared with the analytic run.
    """
    ref = _run(controller, plant="analytic")
    points: list[dict[str, Any]] = []

    def ok(v: float) -> bool:
        res = _run(controller, **{name: v})
        dy, dth = _departure(ref, res)
        passed = converged(res)
        points.append({"value": v, "dy": dy, "dtheta": dth, "passed": passed})
        return passed

    for v in grid:
        ok(v)
    lo, up = 0.0, hi
    if ok(hi):
        lo, up = hi, None
    else:
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + up)
            if ok(mid):
                lo = mid
            else:
                up = mid
    small_fail = [p["value"] for p in points if not p["passed"] and p["value"] <= lo]
    return {"controller": controller, "name": name, "max_ok": lo, "first_fail": up,
            "points": sorted(points, key=lambda p: p["value"]), "not_monotone": small_fail}


def _end_stop_run(out: str) -> dict[str, Any]:
    from ..outputs import write_run

    res = _run(END_STOP_CONTROLLER, end_stops=END_STOPS, duration=5.0)
    d = Path(out) / "runs" / f"{END_STOP_CONTROLLER}-endstops-mujoco"
    d.mkdir(parents=True, exist_ok=True)
    write_run(d, res)
    return {"dir": str(d), "metrics": res.metrics, "reason": res.reason,
            "_signals": {k: res.column(k) for k in ("t", "y", "theta", "u", "contact_force", "n_contacts")}}


def _task(job: tuple[str, str, str]) -> dict[str, Any]:
    kind, controller, out = job
    if kind == "friction":
        return _study(controller, "rail_friction", FRICTION_HI, FRICTION_GRID)
    if kind == "damping":
        return _study(controller, "hinge_damping", DAMPING_HI, DAMPING_GRID)
    return _end_stop_run(out)


def start_runs(out_dir: str | Path, workers: int = 1) -> Callable[[], list[dict[str, Any]]]:
    """Start the bisections, the comparison and the end-stop run (:func:`.runs.pool_map_async`);
    returns the function that waits for their results."""
    # the slowest tasks (iansmc, nnsmc) first, so that the two processes finish together
    order = ("iansmc", "nnsmc", "smc-sat", "smc", "lqr", "stsmc")
    jobs = [(k, c, str(out_dir)) for c in order for k in ("friction", "damping")]
    jobs.append(("endstop", END_STOP_CONTROLLER, str(out_dir)))
    return pool_map_async(_task, jobs, workers)


def departure_figure(studies: dict[tuple[str, str], dict]):
    """max |Δy| between the analytic run and MuJoCo against rail friction and hinge damping, per controller."""
    from . import figures

    plt = figures.plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, name, unit in ((axes[0], "rail_friction", "N"), (axes[1], "hinge_damping", "N m s/rad")):
        for c in CONTROLLERS:
            pts = [p for p in studies[(c, name)]["points"] if math.isfinite(p["dy"])]
            ax.loglog([p["value"] for p in pts], [max(p["dy"], 1e-12) for p in pts], "-",
                      color=figures.COLORS.get(c), lw=1.2, label=c)
            for p in pts:
                ax.plot(p["value"], max(p["dy"], 1e-12), "o" if p["passed"] else "x", color=figures.COLORS.get(c), ms=4)
        ax.axhline(HOLD_DY, color="k", lw=0.8, ls="--")
        ax.set_xlabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("max |y_analytic − y_mujoco| [m]")
    axes[0].set_title("Analytic prediction vs MuJoCo with rail friction")
    axes[1].set_title("... and with hinge damping (dashed: 1 cm; x: fails)")
    axes[1].legend(fontsize=8)
    return figures.tidy(fig)


def end_stop_figure(stop: dict[str, Any]):
    """Position, angle and contact force of the end-stop run against time."""
    from . import figures

    plt = figures.plt
    s = stop["_signals"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    axes[0].plot(s["t"], s["y"], lw=1.2)
    axes[0].axhline(END_STOPS, color="tab:red", lw=0.8, ls="--", label="end stop")
    axes[0].axhline(2.0, color="tab:green", lw=0.8, label="target yd")
    axes[0].set_ylabel("y [m]")
    axes[0].legend(fontsize=8)
    axes[1].plot(s["t"], s["theta"], lw=1.2)
    axes[1].set_ylabel("θ [rad]")
    axes[2].semilogy(s["t"], np.maximum(np.nan_to_num(s["contact_force"]), 1e-1), lw=1.2, color="tab:red")
    axes[2].set_ylabel("contact force [N]")
    axes[2].set_xlabel("t [s]")
    axes[0].set_title(f"{END_STOP_CONTROLLER} on MuJoCo with end stops at |y| = {END_STOPS:g} m")
    for ax in axes:
        ax.grid(alpha=0.3)
    return figures.tidy(fig)


def _figures(out: Path, studies: dict[tuple[str, str], dict], stop: dict[str, Any]) -> list[tuple[str, str]]:
    made = []
    name = "figures/unmodelled_departure.png"
    write_figure(departure_figure(studies), out / name)
    made.append((name, "Where the analytic prediction stops holding: max |Δy| between the analytic run and MuJoCo "
                       "with rail friction or hinge damping, per controller"))
    name = "figures/end_stop.png"
    write_figure(end_stop_figure(stop), out / name)
    made.append((name, f"{END_STOP_CONTROLLER} drives the cart into an end stop at {END_STOPS:g} m: position, angle "
                       "and the contact force recorded in its trajectory"))
    return made


def _fmt_bisect(r: dict[str, Any], unit: str) -> str:
    if r["first_fail"] is None:
        text = f"≥ {r['max_ok']:g} {unit} (upper end of the search)"
    elif r["max_ok"] == 0.0:
        text = f"< {r['first_fail']:g} {unit}"
    else:
        text = f"**{r['max_ok']:g}** {unit} (fails at {r['first_fail']:g})"
    if r["not_monotone"]:
        text += f"; but fails at {', '.join(f'{v:g}' for v in r['not_monotone'])}"
    return text


def _holds_until(points: list[dict[str, Any]]) -> str:
    """Largest value up to which every tried value kept the analytic prediction within tolerance."""
    held = None
    for p in points:
        if p["dy"] <= HOLD_DY and p["dtheta"] <= HOLD_DTH:
            held = p["value"]
        else:
            return (f"{held:g} (not {p['value']:g})" if held is not None else f"< {p['value']:g}")
    return f"≥ {held:g}"


def friction_section(out_dir: str | Path, workers: int = 1, videos: bool = True,
                     runs: Callable[[], list[dict[str, Any]]] | None = None) -> tuple[str, list[tuple[str, str]]]:
    """Run the bisections, the comparison and the end-stop run; return ``(markdown, [(file, caption), ...])``."""
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    results = (runs or start_runs(out, workers))()
    studies = {(r["controller"], r["name"]): r for r in results if "name" in r}
    fric = {c: studies[(c, "rail_friction")] for c in CONTROLLERS}
    damp = {c: studies[(c, "hinge_damping")] for c in CONTROLLERS}
    stop = next(r for r in results if "dir" in r)
    made = _figures(out, studies, stop)
    from .video import optional_video, render_run, report_settings

    settings = report_settings(workers=workers)
    why = optional_video(videos, out, "end_stop.mp4", lambda path: render_run(stop["dir"], path, settings))
    if why is None:
        made.append(("videos/end_stop.mp4", f"{END_STOP_CONTROLLER} hits the end stop at {END_STOPS:g} m (MuJoCo contact)"))
    video_note = "" if why is None else f"(No video: {why}.)"

    sm = stop["metrics"]
    lines = [
        "## Unmodelled dynamics on the MuJoCo plant: rail friction, hinge damping, end stops",
        "",
        "The analytic model has none of these; on the MuJoCo plant they are off by default and set with "
        "`--set rail_friction=F` (Coulomb `frictionloss` of the slider [N]), `--set hinge_damping=c` [N m s/rad] "
        "and `--set end_stops=Y` (two stop boxes the cart hits through MuJoCo contacts, at |y| = Y).  "
        f"Scenario none, mass scale 1 (so the unmodelled term is the only error), {DURATION:g} s.  "
        f"Tolerated = the largest value that passes the convergence criterion (not diverged, |y − 2| ≤ {Y_TOL:g} m "
        f"over the last quarter, |θ| ≤ {THETA_TOL:g} rad), by a coarse bisection on [0, {FRICTION_HI:g}] N and "
        f"[0, {DAMPING_HI:g}] N m s ({BISECTION_STEPS} halvings).  The analytic prediction holds while "
        f"max |Δy| ≤ {HOLD_DY * 100:g} cm and max |Δθ| ≤ {HOLD_DTH:g} rad between the analytic run and MuJoCo, "
        f"checked at {', '.join(f'{v:g}' for v in FRICTION_GRID)} N and {', '.join(f'{v:g}' for v in DAMPING_GRID)} "
        "N m s and at every bisection point.",
        "",
    ]
    lines += md.table(("controller", "tolerated rail friction", "tolerated hinge damping",
                       "analytic holds up to friction [N]", "... up to damping [N m s]"),
                      ([c, _fmt_bisect(fric[c], "N"), _fmt_bisect(damp[c], "N m s"), _holds_until(fric[c]["points"]),
                        _holds_until(damp[c]["points"])] for c in CONTROLLERS))

    def grid_cell(study: dict[str, Any], v: float) -> str:
        p = next(p for p in study["points"] if p["value"] == v)
        return f"{p['dy']:.2g} / {p['dtheta']:.2g}" + ("" if p["passed"] else " (fails)")

    lines += ["", "max |Δy| [m] / max |Δθ| [rad] over the run, analytic vs MuJoCo:", ""]
    lines += md.table(("controller", *(f"F = {v:g} N" for v in FRICTION_GRID), *(f"c = {v:g}" for v in DAMPING_GRID)),
                      ([c, *(grid_cell(fric[c], v) for v in FRICTION_GRID), *(grid_cell(damp[c], v) for v in DAMPING_GRID)]
                       for c in CONTROLLERS))
    first = sm.get("end_stop_contact_time")
    lines += ["",
              f"End stops at |y| = {END_STOPS:g} m with the target at 2 m: {END_STOP_CONTROLLER} drives the cart into "
              f"the stop (first contact at t = {first if first is None else format(first, '.3f')} s, largest contact "
              f"force {sm.get('contact_force_max') or 0:.3g} N); "
              + (f"the run fails: {stop['reason']}." if stop["reason"] else "the run completes."),
              "The trajectory's columns `n_contacts` and `contact_force` hold the contact; the video draws the stops, "
              "the contact points and the force in its caption.", ""]
    for name, caption in made:
        if name.endswith(".png"):
            lines.append(f"![{caption}]({name})")
        else:
            lines.append(f"Video: [{name}]({name}) ({caption}).")
    if video_note:
        lines.append(video_note)
    return "\n".join(lines) + "\n", made
