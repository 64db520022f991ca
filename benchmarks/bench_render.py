#!/usr/bin/env python
"""Cost of nnsmc's video frame loop against a bare ``mujoco.Renderer`` loop.

Measured in one process on one machine, at 640x480 on the camera ``track`` of
the model nnsmc compiles for a finished 10 s MuJoCo run (smc-sat, scenario
none), with the rounds interleaved (bare then nnsmc, nnsmc then bare, ...):

  (a) bare: for each frame, ``qpos``/``qvel`` from the trajectory row,
      ``mj_forward``, ``Renderer.update_scene(data, "track")``,
      ``Renderer.render()`` -- the same scene as nnsmc draws it (floor
      reflection off, no multisampling, shadows on);
  (b) nnsmc: ``FrameRenderer.frame(i)`` on the same rows: the same plus the
      force arrow, the caption and the copy into the output frame.

The overhead is the median over rounds of ``fps_bare / fps_nnsmc - 1`` (goal:
at most 20 %).  Then the wall time of ``nnsmc.report.video.write_video`` for
the whole 10 s run at 30 fps (300 frames, H.264), with 2 worker processes
(goal: at most 10 s on 2 cores) and, for information, with 1 (rendering in
the calling process), alternated, the median of ``--video-reps`` each; it
includes starting the workers, rendering and encoding.  Last, what ``nnsmc reproduce``'s
videos cost: the frame loop without shadows (its videos draw none), and an 8 s three-panel
comparison written in one shared render pool (2 workers) at ``report_settings`` and at
``nnsmc render``'s defaults (the table prints both settings).

    python benchmarks/bench_render.py              # print the table
    python benchmarks/bench_render.py --write      # and update BENCHMARKS.md
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS_MD = ROOT / "BENCHMARKS.md"
START, END = "<!-- bench_render:start -->", "<!-- bench_render:end -->"
GOAL_OVERHEAD = 0.20  # the frame loop adds at most 20 % to a bare Renderer loop
GOAL_WALL = 10.0  # [s] for a 10 s, 30 fps, 640x480 video on 2 cores
WIDTH, HEIGHT, FPS, SECONDS = 640, 480, 30.0, 10.0


from _common import cpu_model


def make_run(out: Path) -> None:
    from nnsmc.outputs import write_run
    from nnsmc.config import resolve
    from nnsmc.runner import run

    cfg = resolve(plant="mujoco", controller="smc-sat", run_values={"duration": str(SECONDS)})
    write_run(out, run(cfg))


def bare_loop(renderer, model, data, rows, mujoco) -> float:
    t0 = time.perf_counter()
    for x in rows:
        data.qpos[0], data.qpos[1] = x[0], x[2]
        data.qvel[0], data.qvel[1] = x[1], x[3]
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, "track")
        renderer.render()
    return len(rows) / (time.perf_counter() - t0)


def nnsmc_loop(fr, indices) -> float:
    t0 = time.perf_counter()
    for i in indices:
        fr.frame(i)
    return len(indices) / (time.perf_counter() - t0)


def measure(run_dir: Path, rounds: int, frames: int, backend: str, video_reps: int) -> dict:
    import mujoco

    from nnsmc.model import CartPoleParams
    from nnsmc.plants.mujoco_plant import build_model
    from nnsmc.report import video

    rec = video.RunRecord.from_dir(run_dir)
    # the camera the bare loop renders with ("track"; the videos' default is "wide": another scene)
    job = video.make_job([rec], video.VideoSettings(width=WIDTH, height=HEIGHT, fps=FPS, camera="track"))
    states = job.panels[0].states
    model = build_model(CartPoleParams(**job.panels[0].params), rec.dt, rec.yd)
    model.vis.quality.offsamples = job.samples  # the scene nnsmc draws
    data = mujoco.MjData(model)
    # the same frame loop without shadows (reproduce's videos, render --no-shadows), in the same rounds
    flat_job = video.make_job([rec], video.VideoSettings(width=WIDTH, height=HEIGHT, fps=FPS, camera="track",
                                                         shadows=False))
    bare_fps, ours_fps, flat_fps, ratios = [], [], [], []
    with video.FrameRenderer(job) as fr, video.FrameRenderer(flat_job) as flat, \
            mujoco.Renderer(model, HEIGHT, WIDTH) as renderer:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0  # the scene nnsmc draws
        warm = list(range(min(5, len(states))))
        bare_loop(renderer, model, data, states[warm], mujoco)
        nnsmc_loop(fr, warm)
        nnsmc_loop(flat, warm)
        for r in range(rounds):
            lo = (r * frames) % max(1, len(states) - frames)
            idx = list(range(lo, lo + frames))
            if r % 2 == 0:  # alternate which loop goes first, so a drift in load favours neither
                b = bare_loop(renderer, model, data, states[idx], mujoco)
                o = nnsmc_loop(fr, idx)
            else:
                o = nnsmc_loop(fr, idx)
                b = bare_loop(renderer, model, data, states[idx], mujoco)
            bare_fps.append(b)
            ours_fps.append(o)
            ratios.append(b / o - 1.0)
            flat_fps.append(nnsmc_loop(flat, idx))
    walls: dict[int, list[float]] = {2: [], 1: []}
    n_frames = 0
    for _ in range(video_reps):  # alternated, like the frame loops
        for workers in (2, 1):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                info = video.write_video(job, Path(tmp) / "bench.mp4", workers=workers, backend=backend)
                walls[workers].append(time.perf_counter() - t0)
                n_frames = info["frames"]
    walls = {w: (statistics.median(x), min(x), max(x), n_frames) for w, x in walls.items()}
    # an 8 s three-panel comparison, as reproduce writes it and at nnsmc render's defaults
    compare: dict[str, list[float]] = {"report": [], "render": []}
    with video.shared_render_pool(2), tempfile.TemporaryDirectory() as tmp:
        video.write_video(video.make_job([rec] * 3, video.report_settings(3, end=0.5)), Path(tmp) / "warm.mp4",
                          workers=2, backend=backend)  # start the workers
        for _ in range(video_reps):
            for name, settings in (("report", video.report_settings(3, end=8.0)),
                                   ("render", video.VideoSettings(end=8.0))):
                t0 = time.perf_counter()
                video.write_video(video.make_job([rec] * 3, settings), Path(tmp) / f"{name}.mp4", workers=2,
                                  backend=backend)
                compare[name].append(time.perf_counter() - t0)
    return {"bare": bare_fps, "ours": ours_fps, "overhead": ratios, "walls": walls, "samples": job.samples,
            "video_reps": video_reps, "flat": flat_fps, "compare": compare}


def _shown(settings) -> str:
    """A video's settings as the table names them: size a panel, rate, shadows."""
    return (f"{settings.width}x{settings.height} a panel, {settings.fps:g} fps, "
            f"{'shadows' if settings.shadows else 'no shadows'}")


def section(res: dict, backend: str, rounds: int, frames: int, load: tuple[float, float, float],
            load_after: tuple[float, float, float]) -> str:
    med = statistics.median
    over = med(res["overhead"])
    wall2, min2, max2, n2 = res["walls"][2]
    wall1, min1, max1, _ = res["walls"][1]
    reps = res["video_reps"]
    import mujoco

    from nnsmc.report import video

    rep, dflt = video.report_settings(3), video.VideoSettings()
    lines = [
        START,
        "## Rendering (`benchmarks/bench_render.py`)",
        "",
        f"{_dt.date.today().isoformat()}, {cpu_model()}, {os.cpu_count()} cores, 1-minute load average "
        f"{load[0]:.2f} before and {load_after[0]:.2f} after the run; MUJOCO_GL={backend}, mujoco {mujoco.__version__}, Python {platform.python_version()}. "
        f"{WIDTH}x{HEIGHT}, camera `track`, shadows on, floor reflection off, multisampling "
        f"{res['samples']}; {rounds} interleaved rounds of "
        f"{frames} frames.",
        "",
        "| measurement | value | goal | met |",
        "|---|---|---|---|",
        f"| bare `mujoco.Renderer` loop (update_scene + render), frames/s, median | {med(res['bare']):.1f} | | |",
        f"| nnsmc frame loop (`FrameRenderer.frame`), frames/s, median | {med(res['ours']):.1f} | | |",
        f"| overhead of the nnsmc loop, median of per-round `bare/nnsmc - 1` "
        f"(min {min(res['overhead']) * 100:+.1f} %, max {max(res['overhead']) * 100:+.1f} %) | {over * 100:+.1f} % "
        f"| <= {GOAL_OVERHEAD * 100:.0f} % | {'yes' if over <= GOAL_OVERHEAD else 'NO'} |",
        f"| `write_video`, {SECONDS:g} s at {FPS:g} fps ({n2} frames, H.264), 2 workers, wall, median of {reps} "
        f"(min {min2:.2f}, max {max2:.2f}) | {wall2:.2f} s | <= {GOAL_WALL:g} s | {'yes' if wall2 <= GOAL_WALL else 'NO'} |",
        f"| the same with 1 worker (rendering in the calling process), for information "
        f"(min {min1:.2f}, max {max1:.2f}) | {wall1:.2f} s | | |",
        f"| the nnsmc frame loop without shadows (`shadows=False`: reproduce's videos, `render --no-shadows`), "
        f"frames/s, median, in the same rounds | {med(res['flat']):.1f} ({med(res['flat']) / med(res['ours']):.2f}x "
        f"the loop with shadows) | | |",
        f"| 8 s three-panel comparison in a shared render pool (2 workers), `report_settings` ({_shown(rep)}), "
        f"wall, median of {reps} | {med(res['compare']['report']):.2f} s | | |",
        f"| the same at `nnsmc render`'s defaults ({_shown(dflt)}), wall, median of {reps} "
        f"| {med(res['compare']['render']):.2f} s | | |",
        "",
        "Rendering is Mesa's software rasteriser (llvmpipe) on the CPU; the frame loop's own work "
        "(state, arrow, caption, copy) is small beside `mjr_render` and `mjr_readPixels`. Other processes "
        "running at the same time slow both loops alike (interleaved rounds) but lengthen the wall times.",
        END,
    ]
    return "\n".join(lines)


def write(sec: str, path: Path) -> None:
    """Replace this script's section of ``path`` (or append it); other sections are left alone."""
    text = path.read_text() if path.is_file() else "# Benchmarks\n"
    pattern = re.compile(re.escape(START) + r".*?" + re.escape(END), re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _: sec, text, count=1)
    else:
        text = text.rstrip("\n") + "\n\n" + sec + "\n"
    tmp = path.with_name(f".{path.name}.part")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=12, help="interleaved rounds (default 12)")
    ap.add_argument("--frames", type=int, default=20, help="frames per round and loop (default 20)")
    ap.add_argument("--video-reps", type=int, default=3, help="videos written per worker count (default 3)")
    ap.add_argument("--gl", choices=("osmesa", "egl"), default=None, help="GL backend (default: nnsmc's choice)")
    ap.add_argument("--write", action="store_true", help=f"replace the bench_render section of {BENCHMARKS_MD.name}")
    ap.add_argument("--file", type=Path, default=BENCHMARKS_MD, help="Markdown file for --write")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.frames < 1 or args.video_reps < 1:
        ap.error("--rounds, --frames and --video-reps must be >= 1")

    sys.path.insert(0, str(ROOT / "src"))
    from nnsmc.report import gl

    backend = gl.select_backend(args.gl)  # before anything imports mujoco
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp)
        make_run(run_dir)
        res = measure(run_dir, args.rounds, args.frames, backend, args.video_reps)
    sec = section(res, backend, args.rounds, args.frames, load, os.getloadavg())
    print(sec)
    if args.write:
        write(sec, args.file)
        print(f"wrote the bench_render section of {args.file}")
    return 0


if __name__ == "__main__":  # the render workers are spawned: they must not rerun this
    raise SystemExit(main())
