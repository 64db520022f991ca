"""``REPORT.html``: one page with the claims, the figures and playable videos of a reproduction.

The page is self-contained for everything small: figures (PNG) are embedded as
``data:`` URIs, and so is each video up to :data:`EMBED_VIDEO_MAX` bytes (the
reproduction's videos are 40-270 kB each, about 1.3 MB together, so the page
stays a single file of about 4 MB).  A larger video is referenced by its path
relative to the page (it sits beside it, in ``videos/``), so that a long
render does not make a page the browser must decode whole before showing
anything.  The page has no scripts and loads nothing from the network.

Video formats follow the file's suffix (``.mp4``: H.264, ``.webm``: VP9);
Debian's chromium plays both.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any, Iterable, Sequence

from .. import outputs

# Largest video embedded into the page [bytes] (chosen: 8 MB, over 30 times the reproduction's largest video;
# beyond it the page references the file beside it).
EMBED_VIDEO_MAX = 8_000_000
MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif",
        ".mp4": "video/mp4", ".webm": "video/webm"}
VIDEO_SUFFIXES = (".mp4", ".webm")

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 70rem; margin: 2rem auto; padding: 0 1rem; color: #222; }
table { border-collapse: collapse; margin: 1rem 0; }
th, td { border: 1px solid #ccc; padding: 0.3rem 0.5rem; vertical-align: top; text-align: left; }
th { background: #f3f3f3; }
td.verdict { font-weight: bold; white-space: nowrap; }
figure { margin: 1.5rem 0; }
figure img, figure video { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9rem; color: #555; }
.note { color: #a00; }
"""


def data_uri(path: Path) -> str:
    """``data:`` URI of the file at ``path`` (MIME type from its suffix)."""
    mime = MIME.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _claims(claims: Sequence[dict[str, Any]]) -> list[str]:
    from .claims import margin_text
    from .sensitivity import sensitivity_text

    rows = ["<table class=\"claims\">",
            "<tr><th>#</th><th>claim</th><th>verdict on the fair designs</th><th>margin to flipping</th>"
            "<th>over a family of admissible designs</th><th>how it was judged</th></tr>"]
    for c in claims:
        held = f" ({', '.join(c.get('holding') or [])})" if c["verdict"] == "partly" and c.get("holding") else ""
        family = sensitivity_text(c.get("sensitivity") or {}).replace("**", "")
        rows.append(f"<tr><td>{_e(c['id'])}</td><td>{_e(c['claim'])}</td><td class=\"verdict\">{_e(c['verdict'] + held)}</td>"
                    f"<td>{_e(margin_text(c.get('margin') or {}))}</td><td>{_e(family)}</td><td>{_e(c['rule'])}</td></tr>")
    rows.append("</table>")
    return rows


def _media(out: Path, name: str, caption: str) -> str:
    """One ``<figure>``: an embedded image, or a video embedded or referenced (see the module docstring)."""
    path = out / name
    if not path.is_file():
        return f"<p class=\"note\">{_e(name)} is missing ({_e(caption)}).</p>"
    cap = f"<figcaption>{_e(caption)} (<code>{_e(name)}</code>)</figcaption>"
    if path.suffix.lower() in VIDEO_SUFFIXES:
        src = data_uri(path) if path.stat().st_size <= EMBED_VIDEO_MAX else Path(name).as_posix()
        mime = MIME[path.suffix.lower()]
        return (f"<figure><video controls preload=\"metadata\" muted playsinline>"
                f"<source src=\"{_e(src)}\" type=\"{mime}\"></video>{cap}</figure>")
    return f"<figure><img src=\"{data_uri(path)}\" alt=\"{_e(caption)}\">{cap}</figure>"


def render_html(out: str | Path, claims: Sequence[dict[str, Any]], figures: Iterable[tuple[str, str]],
                videos: Iterable[tuple[str, str]], title: str = "Reproduction of the paper's cart-pendulum results",
                intro: str = "", video_error: str | None = None) -> str:
    """The page's HTML text.

    Parameters
    ----------
    out : path
        The report's directory; ``figures`` and ``videos`` name files relative to it.
    claims : list of dict
        The claims as in ``claims.json`` (``id``, ``claim``, ``verdict``, ``rule``).
    figures, videos : iterable of (str, str)
        ``(file relative to out, caption)``; a ``.png`` among the videos (the poster) is shown as an image.
    title, intro : str
        Page title and one paragraph below it.
    video_error : str, optional
        Why the videos are missing, shown in their place.
    """
    out = Path(out)
    body = [f"<h1>{_e(title)}</h1>"]
    if intro:
        body.append(f"<p>{_e(intro)}</p>")
    body += ["<p>The full report, with every table, is <a href=\"REPORT.md\">REPORT.md</a>; the numbers are in "
             "<code>claims.json</code> and <code>metrics.json</code>.</p>", "<h2>Claims</h2>", *_claims(claims)]
    videos = list(videos)
    if videos or video_error:
        body.append("<h2>Videos</h2>")
        if video_error:
            body.append(f"<p class=\"note\">Videos were not written: {_e(video_error)}</p>")
        body += [_media(out, name, caption) for name, caption in videos]
    body.append("<h2>Figures</h2>")
    body += [_media(out, name, caption) for name, caption in figures]
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            "<link rel=\"icon\" href=\"data:,\">\n"  # no favicon request: nothing is fetched
            f"<title>{_e(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
            + "\n".join(body) + "\n</body>\n</html>\n")


def write_html(out: str | Path, claims: Sequence[dict[str, Any]], figures: Iterable[tuple[str, str]],
               videos: Iterable[tuple[str, str]], name: str = "REPORT.html", **kwargs: Any) -> Path:
    """Write :func:`render_html` to ``out/name`` atomically and return its path."""
    out = Path(out)
    return outputs.write_atomic(out / name, render_html(out, claims, figures, videos, **kwargs))
