"""report.html: the study report (report.md) as one HTML page, its figures inline.

The converter knows what exorun.reports.report and exorun.reports.protocol_summary write —
headings, pipe tables, paragraphs, `- ` lists, images, **bold**, *italic* and `code` — and no
more: the report needs no Markdown package, and what it writes stays under test here."""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Collection, Mapping, Sequence
from pathlib import PurePosixPath

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.8rem 0; font-size: 0.9rem; }
th, td { border: 1px solid #bbb; padding: 0.25rem 0.5rem; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
tr:nth-child(even) td { background: #fafafa; }
figure { margin: 1.2rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 0.85rem; color: #555; }
code { background: #f4f4f4; padding: 0 0.2rem; }
"""

IMAGE = re.compile(r"^!\[(?P<alt>[^\]]*)\]\((?P<src>[^)\s]+)\)$")
HEADING = re.compile(r"^(?P<level>#{1,6})\s+(?P<text>.*)$")
SEPARATOR = re.compile(r"^\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?$")
INLINE = (
    (re.compile(r"`([^`]+)`"), r"<code>\1</code>"),
    (re.compile(r"\*\*(?=\S)(.+?)(?<=\S)\*\*"), r"<strong>\1</strong>"),
    (re.compile(r"(?<![*\w])\*(?=\S)([^*]+?)(?<=\S)\*(?![*\w])"), r"<em>\1</em>"),
)


def inline(text: str) -> str:
    """One line's text, escaped, with code, bold and italic marked up."""
    out = html.escape(text, quote=False)
    for pattern, replacement in INLINE:
        out = pattern.sub(replacement, out)
    return out


def _cells(line: str) -> list[str]:
    body = line.strip().removeprefix("|").removesuffix("|")
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", body)]


def _table(lines: Sequence[str]) -> str:
    header, body = _cells(lines[0]), [_cells(line) for line in lines[1:] if not SEPARATOR.match(line.strip())]
    head = "".join(f"<th>{inline(c)}</th>" for c in header)
    rows = "".join("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>\n" for row in body)
    return f"<table>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{rows}</tbody>\n</table>"


def _figure(src: str, alt: str, pdfs: Collection[str], images: Mapping[str, bytes]) -> str:
    """An image, embedded when its bytes are given (an MLflow artifact page resolves no relative
    links), captioned with its file name and a link to its vector PDF when there is one."""
    shown = src
    if src in images:
        shown = "data:image/png;base64," + base64.b64encode(images[src]).decode("ascii")
    pdf = str(PurePosixPath(src).with_suffix(".pdf"))
    link = f' · <a href="{html.escape(pdf)}">PDF (vector)</a>' if pdf in pdfs else ""
    return (
        f'<figure><img src="{html.escape(shown)}" alt="{html.escape(alt)}">'
        f"<figcaption>{html.escape(src)}{link}</figcaption></figure>"
    )


def markdown_to_html(text: str, pdfs: Collection[str] = (), images: Mapping[str, bytes] | None = None) -> str:
    """The body of the page: each block of `text` (blank-line separated, tables and images by their lines)."""
    images = images or {}
    out: list[str] = []
    paragraph: list[str] = []
    items: list[str] = []
    table: list[str] = []

    def flush() -> None:
        if paragraph:
            out.append("<p>" + " ".join(inline(p) for p in paragraph) + "</p>")
            paragraph.clear()
        if items:
            out.append("<ul>\n" + "".join(f"<li>{inline(i)}</li>\n" for i in items) + "</ul>")
            items.clear()
        if table:
            out.append(_table(table))
            table.clear()

    for raw in text.splitlines():
        line = raw.strip()
        if line.startswith("|"):
            if not table:
                flush()
            table.append(line)
            continue
        if table:
            flush()
        heading, image = HEADING.match(line), IMAGE.match(line)
        if not line:
            flush()
        elif heading:
            flush()
            level = len(heading["level"])
            out.append(f"<h{level}>{inline(heading['text'])}</h{level}>")
        elif image:
            flush()
            out.append(_figure(image["src"], image["alt"], pdfs, images))
        elif line.startswith("- "):
            if paragraph:
                flush()
            items.append(line[2:])
        elif items:  # a list item's continuation line
            items[-1] += " " + line
        else:
            paragraph.append(line)
    flush()
    return "\n".join(out)


def render_html(report_md: str, figures: list[str], images: Mapping[str, bytes] | None = None) -> str:
    """report.md as a standalone HTML page. `figures` are the figure files as the report links
    them (figures/<name>.png, .pdf): a PNG the Markdown does not show is added under "Figures",
    a PDF beside a PNG becomes its "PDF (vector)" link. `images` maps a PNG's path to its bytes
    to embed it (the page then needs no files beside it)."""
    pdfs = {f for f in figures if f.endswith(".pdf")}
    shown = {m["src"] for m in (IMAGE.match(line.strip()) for line in report_md.splitlines()) if m}
    missing = [f for f in figures if f.endswith(".png") and f not in shown]
    if missing:
        report_md += "\n\n## Further figures\n\n" + "\n".join(f"![{f}]({f})" for f in missing) + "\n"
    title = next((m["text"] for m in map(HEADING.match, report_md.splitlines()) if m), "Study report")
    body = markdown_to_html(report_md, pdfs, images)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n"
    )
