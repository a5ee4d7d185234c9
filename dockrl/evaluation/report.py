"""Reports in three forms: Markdown, one self-contained HTML file, JSON.

A :class:`Report` is a title, an introduction, and sections of text,
tables and figures; :func:`write_report` renders it to ``DIR/<stem>.md``
(figures as ``DIR/figures/<name>.png`` beside it), ``DIR/<stem>.html``
(every figure embedded as a ``data:image/png;base64,`` URI, no external
assets) and ``DIR/<stem>.json`` (the same tables as data, figure captions
and metadata). Used by ``dockrl refine``, ``demo`` and ``reproduce``.

Cell values are JSON scalars or short lists; floats print with 3
significant digits, a ``[lo, hi]`` pair prints as an interval.

>>> format_value(0.123456), format_value([0.1, 0.25]), format_value(None), format_value(12)
('0.123', '[0.1, 0.25]', '—', '12')
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl.errors import ReportError

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class Figure:
    """One PNG image with a caption; ``name`` is its file stem (unique per report).

    The caption should name the dataset revision and policy the figure came
    from, so anyone can rebuild it.
    """

    name: str
    caption: str
    png: bytes

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            msg = f"figure {self.name!r}: name: need letters, digits, '_', '-', '.'"
            raise ReportError(msg)
        if not self.png.startswith(_PNG_MAGIC):
            msg = f"figure {self.name}: png: not PNG data"
            raise ReportError(msg)

    @classmethod
    def from_matplotlib(cls, fig: Any, name: str, caption: str, *, dpi: int = 100) -> Figure:
        """Render a matplotlib figure to PNG and close it."""
        import matplotlib.pyplot as plt

        buf = io.BytesIO()
        # a figure with a layout engine is already tight; "tight" would draw it twice
        has_layout = getattr(fig, "get_layout_engine", lambda: None)() is not None
        try:
            fig.savefig(buf, format="png", dpi=dpi, bbox_inches=None if has_layout else "tight")
        finally:
            plt.close(fig)
        return cls(name=name, caption=caption, png=buf.getvalue())

    def data_uri(self) -> str:
        """The PNG as a ``data:image/png;base64,`` URI."""
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass(frozen=True)
class Table:
    """Rows of named cells; ``columns`` fixes the order (missing cells print as —)."""

    columns: Sequence[str]
    rows: Sequence[dict[str, Any]]
    title: str = ""


@dataclass(frozen=True)
class Section:
    """A heading with text paragraphs, tables and figures, in that order."""

    heading: str
    text: str = ""
    tables: Sequence[Table] = ()
    figures: Sequence[Figure] = ()


@dataclass(frozen=True)
class Report:
    """A titled report; ``metadata`` goes to the JSON (and a details list)."""

    title: str
    intro: str = ""
    sections: Sequence[Section] = ()
    metadata: dict[str, Any] = field(default_factory=dict)

    def figures(self) -> list[Figure]:
        """All figures, in order."""
        return [f for s in self.sections for f in s.figures]


@dataclass(frozen=True)
class ReportPaths:
    """Where :func:`write_report` put its files."""

    markdown: Path
    html: Path
    json: Path
    figures: list[Path]


def format_value(value: Any) -> str:
    """One table cell as text."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "—"
        return f"{value:.3g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return _jsonable(value.item())
    return value


def _check(report: Report) -> None:
    seen: set[str] = set()
    for fig in report.figures():
        if fig.name in seen:
            msg = f"report {report.title!r}: figure {fig.name}: name used twice"
            raise ReportError(msg)
        seen.add(fig.name)


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(report: Report, figure_dir: str = "figures") -> str:
    """Markdown text; figures are referenced as ``figure_dir/<name>.png``."""
    out = [f"# {report.title}", ""]
    if report.intro:
        out += [report.intro, ""]
    for sec in report.sections:
        out += [f"## {sec.heading}", ""]
        if sec.text:
            out += [sec.text, ""]
        for table in sec.tables:
            if table.title:
                out += [f"**{table.title}**", ""]
            cols = list(table.columns)
            out.append("| " + " | ".join(_md_cell(c) for c in cols) + " |")
            out.append("|" + "|".join("---" for _ in cols) + "|")
            for row in table.rows:
                cells = (_md_cell(format_value(row.get(c))) for c in cols)
                out.append("| " + " | ".join(cells) + " |")
            out.append("")
        for fig in sec.figures:
            out += [f"![{_md_cell(fig.caption)}]({figure_dir}/{fig.name}.png)", ""]
            out += [f"*Figure {fig.name}: {fig.caption}*", ""]
    if report.metadata:
        out += ["## Details", ""]
        for key, value in report.metadata.items():
            out.append(f"- **{key}**: {format_value(_jsonable(value))}")
        out.append("")
    return "\n".join(out)


_CSS = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
    "table{border-collapse:collapse;margin:1em 0}"
    "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
    "th{background:#eee}figure{margin:1em 0}img{max-width:100%}"
    "figcaption{font-style:italic;color:#333}"
)


def render_html(report: Report) -> str:
    """One self-contained HTML document (inline CSS, PNGs as data URIs)."""
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(report.title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{e(report.title)}</h1>",
    ]
    if report.intro:
        out += [f"<p>{e(p)}</p>" for p in report.intro.split("\n\n")]
    for sec in report.sections:
        out.append(f"<h2>{e(sec.heading)}</h2>")
        if sec.text:
            out += [f"<p>{e(p)}</p>" for p in sec.text.split("\n\n")]
        for table in sec.tables:
            out.append("<table>")
            if table.title:
                out.append(f"<caption>{e(table.title)}</caption>")
            out.append("<tr>" + "".join(f"<th>{e(c)}</th>" for c in table.columns) + "</tr>")
            for row in table.rows:
                cells = "".join(f"<td>{e(format_value(row.get(c)))}</td>" for c in table.columns)
                out.append(f"<tr>{cells}</tr>")
            out.append("</table>")
        for fig in sec.figures:
            out.append(
                f'<figure id="{e(fig.name)}"><img alt="{e(fig.caption)}" src="{fig.data_uri()}">'
                f"<figcaption>Figure {e(fig.name)}: {e(fig.caption)}</figcaption></figure>"
            )
    if report.metadata:
        out.append("<h2>Details</h2><ul>")
        for key, value in report.metadata.items():
            out.append(f"<li><b>{e(str(key))}</b>: {e(format_value(_jsonable(value)))}</li>")
        out.append("</ul>")
    out.append("</body></html>")
    return "\n".join(out)


def report_to_dict(report: Report, figure_dir: str = "figures") -> dict[str, Any]:
    """The JSON form: tables as row objects, figures by name, caption and file."""
    out: dict[str, Any] = _jsonable(
        {
            "title": report.title,
            "intro": report.intro,
            "metadata": report.metadata,
            "sections": [
                {
                    "heading": s.heading,
                    "text": s.text,
                    "tables": [
                        {"title": t.title, "columns": list(t.columns), "rows": list(t.rows)}
                        for t in s.tables
                    ],
                    "figures": [
                        {"name": f.name, "caption": f.caption, "path": f"{figure_dir}/{f.name}.png"}
                        for f in s.figures
                    ],
                }
                for s in report.sections
            ],
        }
    )
    return out


def write_report(report: Report, out_dir: Path | str, *, stem: str = "report") -> ReportPaths:
    """Write ``<stem>.md``, ``<stem>.html``, ``<stem>.json`` and ``figures/*.png``."""
    _check(report)
    out = Path(out_dir)
    fig_dir = out / "figures"
    try:
        fig_dir.mkdir(parents=True, exist_ok=True)
        fig_paths = []
        for fig in report.figures():
            path = fig_dir / f"{fig.name}.png"
            path.write_bytes(fig.png)
            fig_paths.append(path)
        md = out / f"{stem}.md"
        md.write_text(render_markdown(report), encoding="utf-8")
        page = out / f"{stem}.html"
        page.write_text(render_html(report), encoding="utf-8")
        js = out / f"{stem}.json"
        js.write_text(
            json.dumps(report_to_dict(report), indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
    except OSError as err:
        msg = f"{out}: report: cannot write: {err.strerror}"
        raise ReportError(msg) from err
    return ReportPaths(markdown=md, html=page, json=js, figures=fig_paths)
