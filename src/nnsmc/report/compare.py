"""Comparison videos: several runs side by side, or the analytic run as a ghost.

Side by side: one labelled panel per run (up to three a row), on one time
axis; the arrows share one force scale, so their lengths compare.  A run that
ends earlier (or diverged) stays on its last state with a note.

Ghost: the analytic run of the given directories is drawn translucent (its
bodies added to the MuJoCo run's scene by ``mjv_addGeoms``, tinted and with
alpha 0.35) in the panel of every other run, so that the MuJoCo twin and the
analytic model can be told apart frame by frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from ..errors import InputError
from .video import RunRecord, VideoSettings, make_job, write_video


def panel_titles(records: Sequence[RunRecord]) -> list[str]:
    """Each run's title; the directory name is added where two titles would be the same."""
    titles = [r.title() for r in records]
    if len(set(titles)) < len(titles):
        titles = [f"{Path(r.source).name}: {t}" for r, t in zip(records, titles)]
    return titles


def split_ghost(records: Sequence[RunRecord]) -> tuple[list[RunRecord], RunRecord]:
    """The runs to show solid and the single analytic run to draw as their ghost."""
    analytic = [r for r in records if r.plant == "analytic"]
    if len(records) < 2 or len(analytic) != 1:
        raise InputError(f"--ghost needs exactly one analytic run and at least one other; got {len(analytic)} "
                         f"analytic run(s) among {len(records)}")
    ghost = analytic[0]
    return [r for r in records if r is not ghost], ghost


def compare_video(dirs: Sequence[str | Path | RunRecord], out: str | Path, settings: VideoSettings | None = None, *,
                  ghost: bool = False) -> dict[str, Any]:
    """Write a video comparing the runs in ``dirs`` (run directories or records already read; see the
    module docstring)."""
    if not dirs:
        raise InputError("--compare needs at least one run directory")
    settings = settings or VideoSettings()
    records = [d if isinstance(d, RunRecord) else RunRecord.from_dir(d) for d in dirs]
    ghost_run = None
    if ghost:
        records, ghost_run = split_ghost(records)
    job = make_job(records, settings, titles=panel_titles(records), ghost=ghost_run)
    return write_video(job, out, workers=settings.workers, backend=settings.gl)
