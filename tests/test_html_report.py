"""REPORT.html (issue 15, item 6): one self-contained page, opened in a real headless browser.

The page is built from a real, tiny reproduction (two 1 s runs, no videos, no
robustness sections) and, for the videos, from short renders of one of its
runs written beside it, through :func:`nnsmc.report.html.write_html`, the
function ``reproduce`` calls.  Debian's chromium (``/usr/bin/chromium``),
driven by playwright, must load the page without console errors, fetch
nothing but the page and the files beside it, decode every image and reach a
finite duration > 0 in every ``<video>``; a screenshot goes to the test's
directory and, when ``NNSMC_ARTIFACTS`` is set, into that directory.
"""

from __future__ import annotations

import math
import os
import re
import shutil
from pathlib import Path

import pytest

from nnsmc.report import gl
from nnsmc.report import html as html_mod

CHROMIUM = "/usr/bin/chromium"
# Without these, chromium waits on network connections this machine does not allow.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
RUN = "smc-sat-matched-m1.2-mujoco"


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    """A reproduction's directory: two runs, REPORT.md and REPORT.html, figures, and videos of one run."""
    from nnsmc.report.reproduce import reproduce
    from nnsmc.report.runs import RunSpec

    out = tmp_path_factory.mktemp("html") / "r"
    specs = [RunSpec("smc-sat", p, "matched", 1.2) for p in ("analytic", "mujoco")]
    res = reproduce(out, workers=1, duration=1.0, progress=False, specs=specs, videos=False,
                    robustness=False, sensitivity=0)
    return out, res


def _videos(out: Path) -> list[tuple[str, str]]:
    """Short renders of the reproduction's MuJoCo run, in every format the browser should play."""
    from nnsmc.report.video import VideoSettings, render_run
    from nnsmc.report.video import files

    settings = VideoSettings(width=160, height=120, fps=10, end=0.5, workers=1)
    (out / "videos").mkdir(exist_ok=True)
    made = []
    for suffix in (".mp4", ".webm"):
        if suffix in getattr(files, "VIDEO_SUFFIXES", (".mp4",)):
            render_run(out / "runs" / RUN, out / "videos" / f"run{suffix}", settings)
            made.append((f"videos/run{suffix}", f"smc-sat, matched, first 0.5 s ({suffix[1:]})"))
    return made


def test_reproduce_writes_a_self_contained_report_html(report_dir):
    out, res = report_dir
    page = (out / "REPORT.html").read_text()
    assert page.startswith("<!DOCTYPE html>")
    for c in res["claims"]:
        assert f"<td>{c['id']}</td>" in page and c["verdict"] in page
    assert "|y - yd| &lt;= 0.05 m" in page  # claim 1's rule, escaped for HTML, whole
    srcs = re.findall(r'src="([^"]*)"', page)
    assert len(srcs) == len(res["figures"]) >= 5
    assert all(s.startswith("data:image/png;base64,") for s in srcs)  # figures embedded
    assert "<video" not in page and "http" not in page.replace("http-equiv", "")


@pytest.mark.skipif(not gl.available_backends(), reason="no OpenGL library for headless rendering")
def test_report_html_loads_and_plays_in_chromium(report_dir, tmp_path, monkeypatch):
    # CI must run it (scripts/test.sh installs chromium, the dev extra playwright): a skip there would hide it
    if os.environ.get("CI") == "true":
        from playwright import sync_api
        assert os.access(CHROMIUM, os.X_OK), f"no browser at {CHROMIUM}: scripts/test.sh installs Debian's chromium"
    else:
        sync_api = pytest.importorskip("playwright.sync_api")
        if not os.access(CHROMIUM, os.X_OK):
            pytest.skip(f"no browser at {CHROMIUM} (scripts/test.sh installs Debian's chromium)")
    out, res = report_dir
    videos = _videos(out)
    claims, figures = res["claims"], res["figures"]
    embedded = html_mod.write_html(out, claims, figures, videos)
    monkeypatch.setattr(html_mod, "EMBED_VIDEO_MAX", 0)  # a video too large to embed is linked beside the page
    linked = html_mod.write_html(out, claims, figures, videos, name="REPORT_linked.html")
    assert all(f'src="{name}"' in linked.read_text() for name, _ in videos)
    assert all(f'src="data:video/{Path(name).suffix[1:]};base64,' in embedded.read_text() for name, _ in videos)

    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch_persistent_context(str(tmp_path / "profile"), executable_path=CHROMIUM,
                                                       args=CHROMIUM_ARGS, headless=True)
        try:
            for path in (embedded, linked):
                page = browser.new_page()
                errors, fetched = [], []
                page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.on("request", lambda r: fetched.append(r.url))
                page.goto(path.as_uri(), wait_until="load")
                page.wait_for_function("[...document.querySelectorAll('video')].every(v => v.readyState >= 1 || v.error)",
                                       timeout=30_000)
                state = page.evaluate("""() => ({
                    videos: [...document.querySelectorAll('video')].map(v => [v.duration, v.error && v.error.code]),
                    images: [...document.images].map(i => i.complete && i.naturalWidth > 0)})""")
                shot = tmp_path / f"{path.stem}.png"
                page.screenshot(path=str(shot), full_page=True)
                page.close()
                assert errors == [], errors
                assert len(state["videos"]) == len(videos)
                for duration, error in state["videos"]:
                    assert error is None and math.isfinite(duration) and duration > 0, state["videos"]
                assert len(state["images"]) == len(figures) and all(state["images"])
                local = [u for u in fetched if not u.startswith("data:")]
                assert all(u.startswith(out.as_uri() + "/") for u in local), local  # nothing from the network
                assert shot.stat().st_size > 10_000
                if os.environ.get("NNSMC_ARTIFACTS"):
                    dest = Path(os.environ["NNSMC_ARTIFACTS"])
                    dest.mkdir(parents=True, exist_ok=True)
                    shutil.copy(shot, dest / f"html_report_{shot.name}")
        finally:
            browser.close()
