"""Building blocks of the offline report pages (stage `report`, `efm report compare`).

Everything a page shows is inside the page: images and videos as base64 data URIs, CSS inline,
system fonts only, no scripts, so it opens offline from any folder. Cells are escaped unless they
are `Html` (already-safe markup). Files are written atomically (`models.core.atomic_io.write_atomic`).
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

MISSING = "—"  # a value the upstream stage did not write

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;max-width:1250px;
padding:0 1.2em 3em;color:#1d232a;line-height:1.4}
h1{margin:.6em 0 .2em}h2{border-bottom:2px solid #d0d7de;padding-bottom:.2em;margin-top:1.8em}
h3{margin:1.2em 0 .4em}nav a{margin-right:1em}p.meta{color:#57606a;margin:0}
table{border-collapse:collapse;margin:.4em 0 1em;font-size:.88em}
th,td{border:1px solid #d0d7de;padding:.25em .55em;text-align:right;vertical-align:top}
th{background:#f3f5f7}td.l,th.l{text-align:left}th.g{text-align:center}td{overflow-wrap:anywhere}
.paper{background:#fff8e6}th.paper{background:#fbe7b5}
.ceiling td,td.expert{background:#eef6ee}.ceiling td{font-style:italic}
.not-run{color:#8c2f00;background:#fff1e8;border-left:4px solid #e16f24;padding:.35em .7em;display:inline-block}
.note{color:#57606a;font-size:.88em;max-width:95ch}
.changed td{background:#fff5b1}.added td{background:#dafbe1}.removed td{background:#ffebe9}
.cards{display:flex;flex-wrap:wrap;gap:1em}.card{border:1px solid #d0d7de;border-radius:6px;padding:.6em .9em;
width:370px;box-sizing:border-box}.card td:first-child{white-space:nowrap;overflow-wrap:normal}.card h3{margin:.1em 0 .4em}.card table{font-size:.82em;width:100%}
figure{display:inline-block;margin:.4em 1em .8em 0;vertical-align:top}figcaption{font-size:.8em;color:#57606a}
img,video{max-width:100%;image-rendering:auto}span.n{color:#8b949e;font-size:.8em}
code{background:#f3f5f7;padding:0 .25em;border-radius:3px}
"""


class Html(str):
    """Markup that is already safe; `cell` passes it through unescaped."""


def esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def cell(value: Any) -> str:
    if isinstance(value, Html):
        return value
    if value is None:
        return MISSING
    if isinstance(value, float):
        return esc(fmt(value))
    return esc(value)


def fmt(value: Any, digits: int = 2) -> str:
    """A number for a table: fixed `digits` decimals, ints as ints, non-numbers as text."""
    if value is None:
        return MISSING
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value) or math.isinf(value):
            return str(value)
        return f"{value:.{digits}f}" if abs(value) >= 10 ** (-digits) or value == 0 else f"{value:.3g}"
    return str(value)


def num(value: Any) -> float | None:
    """`value` as a float when it is a real number (not bool), else None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def dig(data: Any, *keys: str) -> Any:
    """data[k1][k2]... or None where any level is missing or not a mapping (partial files never crash)."""
    for k in keys:
        if not isinstance(data, dict) or k not in data:
            return None
        data = data[k]
    return data


def mapping(value: Any) -> dict:
    """`value` when it is a dict, else {} (an upstream file with an odd shape renders as missing)."""
    return value if isinstance(value, dict) else {}


def table(
    headers: Sequence[Any],
    rows: Iterable[Sequence[Any]],
    groups: Sequence[tuple[str, int, str]] = (),
    left: int = 1,
    col_class: Sequence[str] = (),
    row_class: Sequence[str] = (),
) -> Html:
    """An HTML table. `groups`: an optional header row of (label, colspan, css class); the first
    `left` columns are left-aligned; `col_class[i]` / `row_class[j]` add css classes."""

    def cls(i: int, base: str = "") -> str:
        names = " ".join(
            n for n in (base, "l" if i < left else "", col_class[i] if i < len(col_class) else "") if n
        )
        return f' class="{names}"' if names else ""

    out = ["<table>"]
    if groups:  # group header cells are centred
        out.append(
            "<tr>"
            + "".join(
                f'<th colspan="{span}" class="g {c}"' + f">{cell(label)}</th>" for label, span, c in groups
            )
            + "</tr>"
        )
    if any(str(h) for h in headers):  # key/value tables pass empty headers: no header row
        out.append("<tr>" + "".join(f"<th{cls(i)}>{cell(h)}</th>" for i, h in enumerate(headers)) + "</tr>")
    for j, row in enumerate(rows):
        rc = row_class[j] if j < len(row_class) and row_class[j] else ""
        out.append(
            (f'<tr class="{rc}">' if rc else "<tr>")
            + "".join(f"<td{cls(i)}>{cell(v)}</td>" for i, v in enumerate(row))
            + "</tr>"
        )
    out.append("</table>")
    return Html("\n".join(out))


def md_table(headers: Sequence[Any], rows: Iterable[Sequence[Any]]) -> str:
    def c(v: Any) -> str:
        text = fmt(v) if not isinstance(v, str) else v
        return text.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(c(h) for h in headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(c(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def not_run(what: str, detail: str = "") -> Html:
    return Html(
        f'<p class="not-run"><b>not run</b>: {esc(what)}' + (f" — {esc(detail)}" if detail else "") + "</p>"
    )


def note(text: str) -> Html:
    return Html(f'<p class="note">{esc(text)}</p>')


# -- media ------------------------------------------------------------------------------------
IMAGE_MAGIC = {
    b"\x89PNG\r\n\x1a\n": "image/png",
    b"GIF87a": "image/gif",
    b"GIF89a": "image/gif",
    b"\xff\xd8\xff": "image/jpeg",
}


def image_mime(data: bytes) -> str | None:
    return next((m for magic, m in IMAGE_MAGIC.items() if data.startswith(magic)), None)


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def img(data: bytes, alt: str, caption: str | None = None, width: int | None = None) -> Html:
    """A <figure> with the image bytes (PNG, GIF or JPEG) embedded."""
    mime = image_mime(data)
    if mime is None:
        return not_run(alt, "not a PNG, GIF or JPEG file")
    w = f' style="max-width:{int(width)}px"' if width else ""  # never upscaled
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return Html(f'<figure><img src="{data_uri(data, mime)}" alt="{esc(alt)}"{w}>{cap}</figure>')


def img_file(path: Path, caption: str | None = None, width: int | None = None, max_mb: float = 8.0) -> Html:
    size = path.stat().st_size
    if size > max_mb * 2**20:
        return not_run(path.name, f"{size / 2**20:.1f} MiB, over the {max_mb} MiB an embedded image may take")
    return img(path.read_bytes(), path.name, caption or path.name, width)


def figure_png(fig, dpi: int = 90) -> bytes:
    """A matplotlib figure as PNG bytes (closes the figure)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def png_of_array(rgb) -> bytes:
    """An (H, W, 3) uint8 array as PNG bytes."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def first_frame_png(path: Path, width: int = 160) -> bytes | None:
    """The first decodable frame of a video as a small PNG (a poster / thumbnail), None if none decodes."""
    import av

    try:
        with av.open(str(path)) as container:
            for frame in container.decode(video=0):
                im = frame.to_image()
                im.thumbnail((width, width * 4))
                buf = io.BytesIO()
                im.save(buf, format="PNG", optimize=True)
                return buf.getvalue()
    except (av.FFmpegError, OSError, ValueError):
        return None
    return None


def video(path: Path, width: int = 240) -> Html:
    """An mp4 embedded as a <video> data URI with controls; its first frame is the (embedded) poster."""
    poster = first_frame_png(path, width)
    p = f' poster="{data_uri(poster, "image/png")}"' if poster else ""
    return Html(
        f'<figure><video controls muted loop preload="metadata" width="{width}"{p} '
        f'src="{data_uri(path.read_bytes(), "video/mp4")}"></video>'
        f"<figcaption>{esc(path.name)}</figcaption></figure>"
    )


class MediaBudget:
    """The bytes of video the whole page may still embed (videos are the only large items)."""

    def __init__(self, max_mb: float):
        self.left = int(max_mb * 2**20)

    def take(self, size: int) -> bool:
        if size > self.left:
            return False
        self.left -= size
        return True


def videos(paths: Sequence[Path], budget: MediaBudget, max_files: int, width: int = 240) -> Html:
    """Up to `max_files` mp4s within the page's budget; the others are listed, not embedded."""
    shown, skipped = [], []
    for p in paths:
        if len(shown) < max_files and budget.take(p.stat().st_size):
            shown.append(video(p, width))
        else:
            skipped.append(p.name)
    rest = (
        note(
            f"{len(skipped)} more video(s) not embedded (size / count cap in conf/report.yaml): "
            + ", ".join(skipped)
        )
        if skipped
        else ""
    )
    return Html("".join(shown) + rest)


# -- page and files --------------------------------------------------------------------------
def page(title: str, subtitle: str, sections: Sequence[tuple[str, str, str]]) -> str:
    """A whole page: `sections` are (anchor id, title, body html)."""
    nav = " ".join(f'<a href="#{esc(sid)}">{esc(t)}</a>' for sid, t, _ in sections)
    body = "\n".join(f'<section id="{esc(sid)}"><h2>{esc(t)}</h2>\n{b}\n</section>' for sid, t, b in sections)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)}</title><style>{CSS}</style></head>\n<body>\n<h1>{esc(title)}</h1>"
        f'<p class="meta">{esc(subtitle)}</p>\n<nav>{nav}</nav>\n{body}\n</body></html>\n'
    )
