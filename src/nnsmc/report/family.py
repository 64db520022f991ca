"""The report's family section: every controller on every system in the paper's three scenarios, both plants.

Each run is the system's default (its documented start and target, the ``auto`` design on
every system but the cart-pendulum, 20 s at 1 ms) with the paper's scenario scaled to the
system (:attr:`nnsmc.systems.System.scenario_scale`).  A run *succeeds* under the sweeps'
default criterion (:data:`nnsmc.sweep.spec.SUCCESS_DEFAULTS`), read in each system's own
units: not diverged, the actuated coordinate's error ``|x1 - yd|`` at most 0.05 over the
second half of the run and the passive coordinate ``|x3|`` at most 0.5 rad throughout.  For
the crane the residual sway (largest ``|theta|`` over the last quarter) is given beside it.
The analytic and MuJoCo runs are compared row by row (largest ``|dx1|``, ``|dx3|``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import markdown as md

CONTROLLERS = ("smc-sat", "iansmc", "nnsmc", "stsmc", "lqr")
SCENARIOS = ("none", "matched", "unmatched")
PLANTS = ("analytic", "mujoco")
from ..sweep.spec import SUCCESS_DEFAULTS

LATE_ERROR, PASSIVE_MAX = SUCCESS_DEFAULTS["y_err_late_max"], SUCCESS_DEFAULTS["theta_max"]  # the system's units


def _one(system: str, controller: str, scenario: str, plant: str, duration: float) -> Any:
    from ..config import resolve
    from ..runner import run

    cfg = resolve(system=system, plant=plant, controller=controller, scenario=scenario,
                  run_values={"duration": duration})
    return run(cfg)


def succeeded(metrics: dict[str, Any]) -> bool:
    """The section's success criterion: the sweeps' (:func:`nnsmc.sweep.engine.success_of`)."""
    from ..sweep.engine import success_of

    return success_of(metrics, SUCCESS_DEFAULTS)[0]


VIDEO_CONTROLLERS = ("iansmc", "nnsmc")  # the paper's two network controllers, side by side per system
VIDEO_END = 6.0  # [s] every system has settled by then without disturbances (the family table)
STRIP_CONTROLLER, STRIP_TIME = "iansmc", 1.0  # the poster strip: one frame per system


def start_runs(duration: float = 20.0, systems_: tuple[str, ...] | None = None, workers: int = 1,
               progress: bool = False) -> Callable[[], tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]]:
    """Start every (system, controller, scenario, plant) run: the (system, controller) pairs in
    ``workers`` spawned processes (:func:`.runs.pool_map_async`).  Returns the function that waits for
    ``(rows, kept)``: each run's metrics and the plants' differences, in order, and
    ``{system: {controller: result}}`` of the undisturbed MuJoCo runs of :data:`VIDEO_CONTROLLERS`
    (for the videos)."""
    from .. import systems
    from .runs import pool_map_async

    names = systems_ or tuple(systems.SYSTEMS)
    jobs = [(name, controller, duration, progress) for name in names for controller in CONTROLLERS]
    pending = pool_map_async(_controller_runs, jobs, workers)

    def finish() -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]:
        rows: list[dict[str, Any]] = []
        kept: dict[str, dict[str, Any]] = {}
        for (name, controller, _, _), (got, result) in zip(jobs, pending()):
            rows += got
            if result is not None:
                kept.setdefault(name, {})[controller] = result
        return rows, kept

    return finish


def _controller_runs(job: tuple[str, str, float, bool]) -> tuple[list[dict[str, Any]], Any]:
    """The rows of one system's controller, and its undisturbed MuJoCo run if it is one of
    :data:`VIDEO_CONTROLLERS` (else None)."""
    from ..plant_compare import trajectory_differences

    name, controller, duration, progress = job
    rows: list[dict[str, Any]] = []
    kept = None
    for scenario in SCENARIOS:
        res = {p: _one(name, controller, scenario, p, duration) for p in PLANTS}
        if scenario == "none" and controller in VIDEO_CONTROLLERS:
            kept = res["mujoco"]
        diff = trajectory_differences(res["analytic"].data, res["mujoco"].data)
        for plant, r in res.items():
            m = r.metrics
            late = r.t >= 0.75 * r.t[-1]
            sway = float(np.max(np.abs(r.x[late, 2]))) if late.any() and not m["diverged"] else None
            rows.append({"system": name, "controller": controller, "scenario": scenario, "plant": plant,
                         "success": succeeded(m), "y_err_late_max": m["y_err_late_max"],
                         "theta_max": m["theta_max"], "u_max": m["u_max"], "chattering": m["chattering"],
                         "residual_sway": sway, "diverged": m["diverged"], "reason": r.reason,
                         "max_abs_dx1": diff["max_abs_dy"], "max_abs_dx3": diff["max_abs_dtheta"]})
        if progress:
            print(f"  family: {name} {controller} {scenario}", flush=True)
    return rows, kept


def _g(v: Any) -> str:
    return "n/a" if v is None else f"{v:.3g}"


def family_section(out_dir: str | Path, workers: int = 1, videos: bool = True,
                   duration: float = 20.0, systems_: tuple[str, ...] | None = None,
                   runs: Callable[[], tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]] | None = None
                   ) -> tuple[str, list[tuple[str, str]]]:
    """Run the family (every system, or ``systems_``; ``runs``: already started by :func:`start_runs`)
    and return ``(markdown, files)``; writes ``family.json``."""
    from .. import outputs, systems

    out = Path(out_dir)
    rows, kept = (runs or start_runs(duration, systems_, workers))()
    outputs.write_json(out / "family.json", rows)
    names = list(dict.fromkeys(r["system"] for r in rows))
    lines = ["## The underactuated family: every controller on every system", "",
             "Each system's default run (documented start and target, the `auto` surface design on every system "
             f"but the cart-pendulum, {duration:g} s at 1 ms), the paper's scenarios scaled to the system "
             "(docs/systems/README.md).  Success: not diverged, |x1 − yd| ≤ "
             f"{LATE_ERROR:g} (the actuated coordinate's unit) over the second half and |x3| ≤ {PASSIVE_MAX:g} rad "
             "throughout.  Cells: successes on the analytic / MuJoCo plant out of the three scenarios.", ""]
    header = ("controller",) + tuple(names)
    table_rows = []
    for c in CONTROLLERS:
        cells = [c]
        for name in names:
            got = {p: sum(r["success"] for r in rows if r["system"] == name and r["controller"] == c and r["plant"] == p)
                   for p in PLANTS}
            cells.append(f"{got['analytic']}/3 · {got['mujoco']}/3")
        table_rows.append(cells)
    lines += md.table(header, table_rows)
    lines += ["", "Per run (MuJoCo plant; the analytic plant's largest difference from it beside):", ""]
    detail = []
    for r in rows:
        if r["plant"] != "mujoco":
            continue
        s = systems.get(r["system"])
        (x1, u1), _, (x3, u3), _ = s.coordinates
        detail.append([r["system"], r["controller"], r["scenario"], "yes" if r["success"] else "**no**",
                       f"{_g(r['y_err_late_max'])} {u1}", f"{_g(r['theta_max'])} {u3}",
                       f"{_g(r['u_max'])} {s.input[1]}" + ("" if s.u_max is None else f" (limit {s.u_max:.3g})"),
                       _g(r["residual_sway"]) if s.sway else "",
                       f"{_g(r['max_abs_dx1'])} / {_g(r['max_abs_dx3'])}"])
    lines += md.table(("system", "controller", "scenario", "success", "late max |x1 − yd|", "max |x3|", "max |u|",
                       "crane: residual sway [rad]", "analytic vs MuJoCo max |dx1| / |dx3|"), detail)
    files: list[tuple[str, str]] = []
    why = _videos(out, kept, videos, workers, files)
    if why is not None:
        lines += ["", f"(No family videos or strip: {why}.)"]
    return "\n".join(lines), files


def _videos(out: Path, kept: dict[str, dict[str, Any]], enabled: bool, workers: int,
            files: list[tuple[str, str]]) -> str | None:
    """One comparison video per system (:data:`VIDEO_CONTROLLERS`, MuJoCo, no disturbance, the first
    :data:`VIDEO_END` s) and the poster strip ``figures/family_strip.png`` (one frame per system);
    ``None`` or why there are none (videos off, no OpenGL or ffmpeg)."""
    from ..errors import RenderError
    from .video import RunRecord, VideoSettings, make_job, report_settings, write_poster, write_video

    if not enabled:
        return "videos are off (--no-video)"
    try:
        (out / "videos").mkdir(exist_ok=True)
        (out / "figures").mkdir(exist_ok=True)
        tiles = []
        for name, results in kept.items():
            shown = [c for c in VIDEO_CONTROLLERS if c in results]
            settings = report_settings(len(shown), end=VIDEO_END, workers=workers)  # a panel per run shown
            job = make_job([RunRecord.from_result(results[c]) for c in shown], settings,
                           titles=[f"{name}: {c}" for c in shown])
            write_video(job, out / "videos" / f"family_{name}.mp4", workers=workers, backend=settings.gl)
            files.append((f"videos/family_{name}.mp4", f"{name}: {' and '.join(shown)} side by side "
                          f"(MuJoCo, no disturbance, first {VIDEO_END:g} s)"))
            if STRIP_CONTROLLER in results:
                tile = out / "figures" / f"family_{name}_tile.png"
                write_poster(RunRecord.from_result(results[STRIP_CONTROLLER]), tile, times=[STRIP_TIME],
                             settings=VideoSettings(width=360, height=300, samples=4), titles=[name])
                tiles.append(tile)
        if tiles:
            _strip(tiles, out / "figures" / "family_strip.png")
            files.append(("figures/family_strip.png", f"The family: {STRIP_CONTROLLER} on every system at "
                          f"t = {STRIP_TIME:g} s (MuJoCo)"))
    except RenderError as exc:
        return str(exc)
    return None


def _strip(tiles: list[Path], out: Path) -> None:
    """The tiles side by side (one row), then the tiles removed."""
    import io

    from PIL import Image

    from .. import outputs

    images = [Image.open(t).convert("RGB") for t in tiles]
    height = max(im.height for im in images)
    strip = Image.new("RGB", (sum(im.width for im in images) + 4 * (len(images) - 1), height), (255, 255, 255))
    x = 0
    for im in images:
        strip.paste(im, (x, 0))
        x += im.width + 4
    buf = io.BytesIO()
    strip.save(buf, format="PNG")
    outputs.write_atomic(out, buf.getvalue())
    for t in tiles:
        t.unlink()
