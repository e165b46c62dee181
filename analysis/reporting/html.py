"""A report (:class:`~vservo.analysis.reporting.document.Document`) as one self-contained page.

The page is written from the document's data, every text escaped (``html.escape``);
every figure is read from the report's folder and embedded as a base64 ``data:`` URI, so
the page needs nothing beside it and no network. A figure marked ``natural_size`` (a
block diagram) is shown at its own size in a box that scrolls, with a link to the file
itself. A camera-view video can be embedded the same way, and a replay page linked (a
replay is a few MB of meshcat JavaScript, better opened on its own).
"""

import base64
import html
import os
from pathlib import Path

from vservo.analysis.reporting.document import Document, Figure, Paragraph, Styled, Table, plain
from vservo.support.files import atomic_output

__all__ = ["MEDIA_TYPES", "data_uri", "html_page", "html_report"]

MEDIA_TYPES = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg",
               ".jpeg": "image/jpeg", ".gif": "image/gif", ".webm": "video/webm",
               ".mp4": "video/mp4"}
"""Media type of each file suffix the page can embed."""

_STYLE = """
body { font: 16px/1.5 sans-serif; max-width: 60em; margin: 2em auto; padding: 0 1em;
       color: #222; }
img, video { max-width: 100%; }
figure { margin: 1em 0; }
figcaption { font-size: 90%; color: #555; }
.natural-size { overflow: auto; max-height: 85vh; border: 1px solid #ccc; }
.natural-size img { max-width: none; display: block; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.6em; vertical-align: top; }
th { background: #eee; }
code { background: #f4f4f4; }
"""

_TAGS = {"code": "code", "emphasis": "em", "strong": "strong"}


def data_uri(path) -> str:
    """The file at ``path`` as a base64 ``data:`` URI (its type from its suffix)."""
    path = Path(path)
    media = MEDIA_TYPES.get(path.suffix.lower())
    if media is None:
        raise ValueError(f"cannot embed '{path.name}': not one of {', '.join(MEDIA_TYPES)}")
    if not path.is_file():
        raise FileNotFoundError(f"report figure '{path}' does not exist")
    return f"data:{media};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def _local(name: str) -> str:
    if "://" in name or name.startswith("//") or name.startswith("data:"):
        raise ValueError(f"report figure '{name}' is not a local file")
    return name


def _runs(runs) -> str:
    if isinstance(runs, str | Styled):
        runs = (runs,)
    return "".join(f"<{_TAGS[r.style]}>{html.escape(r.text)}</{_TAGS[r.style]}>"
                   if isinstance(r, Styled) else html.escape(r) for r in runs)


def _link(target: Path, page: Path) -> str:
    """``target`` relative to the folder of ``page``, as an escaped href."""
    return html.escape(Path(os.path.relpath(target.resolve(), page.parent.resolve()))
                       .as_posix())


def _figure(figure: Figure, folder: Path, page: Path) -> str:
    source = folder / _local(figure.file)
    image = f'<img src="{data_uri(source)}" alt="{html.escape(figure.title)}">'
    caption = html.escape(figure.title)
    if figure.natural_size:
        image = f'<div class="natural-size">{image}</div>'
        caption += (f' (at its own size: scroll it, or <a href="{_link(source, page)}">open '
                    f"{html.escape(source.name)}</a> to zoom)")
    return f"<figure>\n{image}\n<figcaption>{caption}</figcaption>\n</figure>"


def _block(block, folder: Path, page: Path) -> str:
    if isinstance(block, Paragraph):
        return f"<p>{_runs(block.runs)}</p>"
    if isinstance(block, Table):
        head = "".join(f"<th>{_runs(cell)}</th>" for cell in block.header)
        body = "\n".join("<tr>" + "".join(f"<td>{_runs(cell)}</td>" for cell in row) + "</tr>"
                         for row in block.rows)
        return f"<table>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody>\n</table>"
    if isinstance(block, Figure):
        return _figure(block, folder, page)
    raise TypeError(f"a report section holds paragraphs, tables and figures, not "
                    f"{type(block).__name__}")


def html_page(document: Document, folder, page, *, video=None, replay=None) -> str:
    """The HTML text of ``document``, its figures read from ``folder``.

    Parameters
    ----------
    document : Document
        The report.
    folder : path-like
        Where its figures are (their file names are relative to it).
    page : path-like
        Where the page will be written (links are relative to it).
    video : path-like, optional
        A camera-view video (``.webm``) to embed at the end, under "Camera view".
    replay : path-like, optional
        A replay page to link to at the end (linked relative to the page, not embedded).

    """
    folder, page = Path(folder), Path(page)
    parts = [f"<h1>{_runs(document.title)}</h1>"]
    for section in document.sections:
        parts.append(f"<h2>{html.escape(section.title)}</h2>")
        parts.extend(_block(block, folder, page) for block in section.blocks)
    if video is not None:
        parts.append('<h2>Camera view</h2>\n<video controls muted loop src="'
                     f'{data_uri(video)}"></video>')
    if replay is not None:
        parts.append(f'<p><a href="{_link(Path(replay), page)}">Replay of the run in 3D</a> '
                     "(Meshcat; opens offline)</p>")
    body = "\n".join(parts)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(plain(document.title))}</title>\n<style>{_STYLE}</style>\n"
            f"</head>\n<body>\n{body}\n</body>\n</html>\n")


def html_report(document: Document, folder, out_path=None, *, video=None,
                replay=None) -> Path:
    """Write ``document`` as one self-contained HTML page; return its path.

    ``out_path`` is ``folder/report.html`` by default; the other arguments are
    :func:`html_page`'s.
    """
    folder = Path(folder)
    out = Path(out_path) if out_path is not None else folder / "report.html"
    text = html_page(document, folder, out, video=video, replay=replay)
    with atomic_output(out) as handle:
        handle.write(text.encode("utf-8"))
    return out
