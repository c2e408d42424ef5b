"""``report.html`` from the text of ``report.md``: one self-contained page (images embedded as
base64 PNGs, inline CSS, no scripts, no external resources) that reads on a phone and on a
laptop screen (viewport meta tag, images at most the page's width, wide tables scroll; on a
phone-width screen the figures keep their own pixel size, so their labels stay readable, and
scroll sideways in their own box).

Only the Markdown :mod:`hapsmodel.reporting.markdown` writes is understood: ``#`` headings,
image lines ``![alt](file)``, tables, ``* `` bullets, paragraphs, ``**bold**`` and
```` `code` ````.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Mapping

__all__ = ["report_html"]

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 auto;
       padding: 0.8em; max-width: 1100px; line-height: 1.45; color: #222; }
img { max-width: 100%; height: auto; display: block; margin: 0.5em 0; }
.figure { overflow-x: auto; }
@media (max-width: 700px) { .figure img { max-width: none; width: auto; } }
.table { overflow-x: auto; margin: 0.6em 0; }
table { border-collapse: collapse; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; white-space: nowrap; }
th { background: #f2f2f2; }
td:first-child, th:first-child { text-align: left; }
code { background: #f4f4f4; padding: 0 0.2em; word-break: break-all; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; border-bottom: 1px solid #ddd; }
h3 { font-size: 1.1em; } h4 { font-size: 1em; }
"""

_IMAGE = re.compile(r"^!\[(?P<alt>[^\]]*)\]\((?P<file>[^)]+)\)$")


def _inline(text: str) -> str:
    """Escaped text with ``**bold**`` and ```code``` spans."""
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def _row(line: str, tag: str) -> str:
    cells = [c.strip() for c in line.strip().strip("|").split("|")]
    return "<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in cells) + "</tr>"


def _table(lines: list[str]) -> str:
    body = "".join(_row(line, "td") for line in lines[2:])
    return f'<div class="table"><table><thead>{_row(lines[0], "th")}</thead><tbody>{body}' \
        "</tbody></table></div>"


def _image(alt: str, file: str, images: Mapping[str, bytes]) -> str:
    data = base64.b64encode(images[file]).decode("ascii")
    image = f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
    return f'<div class="figure">{image}</div>'


def _blocks(markdown: str) -> list[list[str]]:
    """The text cut into blocks at blank lines."""
    blocks, current = [], []
    for line in markdown.splitlines():
        if line.strip():
            current.append(line)
        elif current:
            blocks.append(current)
            current = []
    return blocks + ([current] if current else [])


def _block(lines: list[str], images: Mapping[str, bytes]) -> str:
    first = lines[0]
    heading = re.match(r"^(#{1,6}) (.*)$", first)
    if heading:
        level = len(heading[1])
        return f"<h{level}>{_inline(heading[2])}</h{level}>"
    image = _IMAGE.match(first)
    if image and len(lines) == 1:
        return _image(image["alt"], image["file"], images)
    if first.startswith("|"):
        return _table(lines)
    if first.startswith("* "):
        return "<ul>" + "".join(f"<li>{_inline(line[2:])}</li>" for line in lines) + "</ul>"
    return f"<p>{_inline(' '.join(lines))}</p>"


def report_html(markdown: str, images: Mapping[str, bytes], title: str = "hapsmodel report") -> str:
    """The page of a report's Markdown, with the linked images embedded.

    Parameters
    ----------
    markdown : str
        The text of ``report.md``.
    images : mapping of str -> bytes
        The PNG bytes of every image file the text links.
    """
    body = "\n".join(_block(lines, images) for lines in _blocks(markdown))
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        '<link rel="icon" href="data:,">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f"{body}\n</body>\n</html>\n"
    )
