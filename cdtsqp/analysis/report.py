"""A small document model rendered twice: Markdown (plots linked) and self-contained HTML.

A report is a list of blocks (heading, paragraph, table, figure, list). ``to_markdown`` links
the PNGs next to report.md; ``to_html`` embeds them as base64 data URIs, so report.html can be
mailed or archived alone. Inline text may use ``**bold**`` and ```code```, rendered in both.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union


@dataclass
class Heading:
    text: str
    level: int = 2


@dataclass
class Para:
    text: str
    style: str = ""  # "", "note" (muted), "verdict-ok", "verdict-bad", "verdict-partial"


@dataclass
class Table:
    header: list[str]
    rows: list[list[Any]]
    caption: str = ""
    row_styles: list[str] = field(default_factory=list)  # per row: "", "ok", "bad", "partial"


@dataclass
class Figure:
    path: Path
    caption: str


@dataclass
class Bullets:
    items: list[str]


Block = Union[Heading, Para, Table, Figure, Bullets]


def fmt(x: Any, digits: int = 4) -> str:
    """A table cell: None → "—", bools → yes/no, floats with ``digits`` significant digits."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if x != x:
            return "—"
        return f"{x:.{digits}g}"
    return str(x)


# ------------------------------------------------------------------------------ Markdown


def _md_cell(x: Any) -> str:
    return fmt(x).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: list[Block], base: Path) -> str:
    """Markdown text; figure paths are written relative to ``base`` (report.md's directory)."""
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"{'#' * b.level} {b.text}\n")
        elif isinstance(b, Para):
            out.append((f"> {b.text}" if b.style == "note" else b.text) + "\n")
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {i}" for i in b.items) + "\n")
        elif isinstance(b, Table):
            if b.caption:
                out.append(f"*{b.caption}*\n")
            out.append("| " + " | ".join(_md_cell(h) for h in b.header) + " |")
            out.append("|" + "|".join("---" for _ in b.header) + "|")
            out.extend("| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows)
            out.append("")
        elif isinstance(b, Figure):
            rel = Path(b.path).resolve().relative_to(Path(base).resolve()) if _inside(b.path, base) else b.path
            out.append(f"![{b.caption}]({Path(rel).as_posix()})\n\n*{b.caption}*\n")
    return "\n".join(out)


def _inside(p: Path, base: Path) -> bool:
    try:
        Path(p).resolve().relative_to(Path(base).resolve())
        return True
    except ValueError:
        return False


# ------------------------------------------------------------------------------ HTML

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;max-width:1180px;margin:2em auto;
padding:0 1.2em;color:#1d232a;line-height:1.45;background:#fbfbfc}
h1{font-size:1.7em;border-bottom:3px solid #2b6cb0;padding-bottom:.25em}
h2{font-size:1.3em;margin-top:2em;border-bottom:1px solid #d5dae1;padding-bottom:.2em}
h3{font-size:1.1em;margin-top:1.5em}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.86em;background:#fff;display:block;overflow-x:auto}
th,td{border:1px solid #d5dae1;padding:.32em .6em;text-align:left;vertical-align:top}
th{background:#edf2f7;position:sticky;top:0}
tr:nth-child(even) td{background:#f7f9fb}
tr.ok td:first-child,span.ok{border-left:5px solid #2f855a}
tr.bad td:first-child,span.bad{border-left:5px solid #c53030}
tr.partial td:first-child,span.partial{border-left:5px solid #d69e2e}
caption{caption-side:top;text-align:left;font-style:italic;color:#4a5568;padding:.2em 0}
figure{margin:1em 0 2em;background:#fff;border:1px solid #e2e8f0;padding:.6em;border-radius:6px}
figure img{max-width:100%;height:auto;display:block;margin:auto}
figcaption{color:#4a5568;font-size:.9em;margin-top:.4em}
p.note{color:#4a5568;font-size:.92em;border-left:3px solid #cbd5e0;padding-left:.8em}
code{background:#edf2f7;padding:0 .25em;border-radius:3px;font-size:.92em}
td.v-ok{color:#22543d;background:#c6f6d5 !important;font-weight:600;white-space:nowrap}
td.v-bad{color:#742a2a;background:#fed7d7 !important;font-weight:600;white-space:nowrap}
td.v-partial{color:#744210;background:#fefcbf !important;font-weight:600;white-space:nowrap}
"""
_VERDICT_CLASS = {"holds": "v-ok", "partly holds": "v-partial", "does not hold": "v-bad", "not evaluated": "v-partial"}


def _td(c: Any) -> str:
    text = fmt(c)
    cls = _VERDICT_CLASS.get(text.lower())
    return f"<td class='{cls}'>{_inline(text)}</td>" if cls else f"<td>{_inline(text)}</td>"


def _inline(text: str) -> str:
    t = html.escape(str(text))
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f"data:image/png;base64,{data}"


def to_html(blocks: list[Block], title: str) -> str:
    """One self-contained HTML page (CSS inline, PNGs embedded as base64)."""
    out = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
           "<meta name='viewport' content='width=device-width, initial-scale=1'>",
           f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"]
    for b in blocks:
        if isinstance(b, Heading):
            lv = min(max(b.level, 1), 4)
            out.append(f"<h{lv}>{_inline(b.text)}</h{lv}>")
        elif isinstance(b, Para):
            cls = f" class='{b.style}'" if b.style else ""
            out.append(f"<p{cls}>{_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Table):
            rows = []
            for k, row in enumerate(b.rows):
                st = b.row_styles[k] if k < len(b.row_styles) else ""
                cls = f" class='{st}'" if st else ""
                rows.append(f"<tr{cls}>" + "".join(_td(c) for c in row) + "</tr>")
            cap = f"<caption>{_inline(b.caption)}</caption>" if b.caption else ""
            head = "".join(f"<th>{_inline(h)}</th>" for h in b.header)
            out.append(f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>")
        elif isinstance(b, Figure):
            out.append(f"<figure><img alt='{html.escape(b.caption)}' src='{_img(b.path)}'>"
                       f"<figcaption>{_inline(b.caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(blocks: list[Block], out: Path, title: str) -> tuple[Path, Path]:
    """report.md and report.html in directory ``out``."""
    out = Path(out)
    md, page = out / "report.md", out / "report.html"
    md.write_text(to_markdown(blocks, out), encoding="utf-8")
    page.write_text(to_html(blocks, title), encoding="utf-8")
    return md, page
