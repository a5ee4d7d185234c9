"""Reports in three forms: Markdown, one self-contained HTML file, JSON.

A :class:`Report` is a title, an introduction, and sections of text,
tables and figures; :func:`write_report` renders it to ``DIR/<stem>.md``
(figures as ``DIR/figures/<name>.png`` beside it), ``DIR/<stem>.html``
(every figure embedded as a ``data:image/png;base64,`` URI, no external
assets) and ``DIR/<stem>.json`` (the same tables as data, figure captions
and metadata). Used by ``dockrl refine``, ``demo`` and ``reproduce``.

Cell values are JSON scalars, short lists or small objects; floats print
with 3 significant digits, a ``[lo, hi]`` pair prints as an interval, an
object as ``key: value`` pairs (never a Python repr). Column headers are the
table's ``labels`` (words with units), else the key with spaces. The
metadata becomes the "Details" tables (:func:`details_tables`); ``links``
(relative to the report) are listed under the introduction. Pages fit a
1280-px window: long cells wrap instead of widening the page.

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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl.errors import ReportError
from dockrl.io.display import mark_controls, markdown_text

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
    """Rows of named cells; ``columns`` fixes the order (missing cells print as —).

    ``labels`` maps a column key to its header (words with units, e.g.
    ``"success_ci": "success (95 % CI)"``); other headers are the key with
    spaces for underscores.
    """

    columns: Sequence[str]
    rows: Sequence[dict[str, Any]]
    title: str = ""
    labels: Mapping[str, str] = field(default_factory=dict)

    def header(self, column: str) -> str:
        """The header text of a column.

        >>> Table(["mean_steps", "n"], [], labels={"n": "runs"}).header("mean_steps")
        'mean steps'
        """
        return self.labels.get(column) or column.replace("_", " ")


@dataclass(frozen=True)
class Link:
    """A link listed under the report's introduction (``href`` relative to the report)."""

    text: str
    href: str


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
    links: Sequence[Link] = ()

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
    if isinstance(value, Mapping):
        return ", ".join(f"{k}: {format_value(v)}" for k, v in value.items()) or "—"
    return str(value)


def rate_cell(count: int | None, n: int | None, ci: Sequence[float] | None) -> str:
    """A count of n with its 95 % interval as one cell.

    >>> rate_cell(7, 10, [0.397, 0.892]), rate_cell(None, 10, None)
    ('7/10 (40–89 %)', '—')
    """
    if count is None or n is None:
        return "—"
    if not ci or len(ci) != 2:
        return f"{count}/{n}"
    return f"{count}/{n} ({100 * ci[0]:.0f}–{100 * ci[1]:.0f} %)"


def details_tables(metadata: Mapping[str, Any]) -> list[Table]:
    """The "Details" section as tables: an object of objects → one row per entry,
    an object of values → (name, value) rows, plain values → one (name, value) table.

    >>> meta = {"seed": 0, "settings": {"a": 1}, "stages": {"s": {"k": 1}}}
    >>> [t.title for t in details_tables(meta)]
    ['report', 'settings', 'stages']
    """
    plain: list[dict[str, Any]] = []
    tables: list[Table] = []
    for key, raw in metadata.items():
        value = _jsonable(raw)
        if isinstance(value, dict) and value and all(isinstance(v, dict) for v in value.values()):
            columns = list(dict.fromkeys(c for v in value.values() for c in v))
            rows = [{"name": name, **v} for name, v in value.items()]
            tables.append(Table(["name", *columns], rows, title=str(key)))
        elif isinstance(value, dict):
            rows = [{"name": k, "value": v} for k, v in value.items()]
            tables.append(Table(["name", "value"], rows, title=str(key)))
        else:
            plain.append({"name": key, "value": value})
    if plain:
        tables.insert(0, Table(["name", "value"], plain, title="report"))
    return tables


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
    """A table cell, title or caption: shown as the text it is (a recording's strings
    reach the tables), :func:`~dockrl.io.display.markdown_text`."""
    return markdown_text(text)


def _e(text: str) -> str:
    """HTML-escaped, bidi controls shown (:func:`~dockrl.io.display.mark_controls`)."""
    return mark_controls(html.escape(text))


def _md_table(table: Table) -> list[str]:
    out: list[str] = []
    if table.title:
        out += [f"**{_md_cell(table.title)}**", ""]
    cols = list(table.columns)
    out.append("| " + " | ".join(_md_cell(table.header(c)) for c in cols) + " |")
    out.append("|" + "|".join("---" for _ in cols) + "|")
    for row in table.rows:
        cells = (_md_cell(format_value(row.get(c))) for c in cols)
        out.append("| " + " | ".join(cells) + " |")
    out.append("")
    return out


def render_markdown(report: Report, figure_dir: str = "figures") -> str:
    """Markdown text; figures are referenced as ``figure_dir/<name>.png``."""
    out = [f"# {_md_cell(report.title)}", ""]
    if report.intro:
        out += [report.intro, ""]
    if report.links:
        out += [f"- [{_md_cell(link.text)}]({link.href})" for link in report.links]
        out.append("")
    for sec in report.sections:
        out += [f"## {_md_cell(sec.heading)}", ""]
        if sec.text:
            out += [sec.text, ""]
        for table in sec.tables:
            out += _md_table(table)
        for fig in sec.figures:
            out += [f"![{_md_cell(fig.caption)}]({figure_dir}/{fig.name}.png)", ""]
            out += [f"*Figure {fig.name}: {fig.caption}*", ""]
    if report.metadata:
        out += ["## Details", ""]
        for table in details_tables(report.metadata):
            out += _md_table(table)
    return mark_controls("\n".join(out))  # the authored text too


_CSS = (
    "body{font-family:sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;"
    "overflow-wrap:anywhere}"
    "table{border-collapse:collapse;margin:1em 0;font-size:13px;max-width:100%}"
    "caption{text-align:left;font-weight:bold;padding:2px 0}"
    "td,th{border:1px solid #bbb;padding:3px 6px;text-align:right;overflow-wrap:break-word}"
    "th{background:#eee;overflow-wrap:normal}figure{margin:1em 0}img{max-width:100%;height:auto}"
    "figcaption{font-style:italic;color:#333}"
)


def _breakable(text: str) -> str:
    """Escaped cell text that may wrap after ``/``, ``@``, ``_`` and ``,`` (paths, refs,
    keys), never inside a word.

    >>> _breakable("lab/dock@3f2a <x>")
    'lab/<wbr>dock@<wbr>3f2a &lt;x&gt;'
    """
    out = _e(text)
    for ch in "/@_,":
        out = out.replace(ch, ch + "<wbr>")
    return out


def _html_table(table: Table) -> list[str]:
    e = _e
    out = ["<table>"]
    if table.title:
        out.append(f"<caption>{e(table.title)}</caption>")
    out.append("<tr>" + "".join(f"<th>{e(table.header(c))}</th>" for c in table.columns) + "</tr>")
    for row in table.rows:
        cells = "".join(f"<td>{_breakable(format_value(row.get(c)))}</td>" for c in table.columns)
        out.append(f"<tr>{cells}</tr>")
    out.append("</table>")
    return out


def render_html(report: Report) -> str:
    """One self-contained HTML document (inline CSS, PNGs as data URIs)."""
    e = _e
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(report.title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{e(report.title)}</h1>",
    ]
    if report.intro:
        out += [f"<p>{e(p)}</p>" for p in report.intro.split("\n\n")]
    if report.links:
        items = "".join(f'<li><a href="{e(k.href)}">{e(k.text)}</a></li>' for k in report.links)
        out.append(f"<ul>{items}</ul>")
    for sec in report.sections:
        out.append(f"<h2>{e(sec.heading)}</h2>")
        if sec.text:
            out += [f"<p>{e(p)}</p>" for p in sec.text.split("\n\n")]
        for table in sec.tables:
            out += _html_table(table)
        for fig in sec.figures:
            out.append(
                f'<figure id="{e(fig.name)}"><img alt="{e(fig.caption)}" src="{fig.data_uri()}">'
                f"<figcaption>Figure {e(fig.name)}: {e(fig.caption)}</figcaption></figure>"
            )
    if report.metadata:
        out.append("<h2>Details</h2>")
        for table in details_tables(report.metadata):
            out += _html_table(table)
    out.append("</body></html>")
    return "\n".join(out)


def report_to_dict(report: Report, figure_dir: str = "figures") -> dict[str, Any]:
    """The JSON form: tables as row objects, figures by name, caption and file."""
    out: dict[str, Any] = _jsonable(
        {
            "title": report.title,
            "intro": report.intro,
            "metadata": report.metadata,
            "links": [{"text": k.text, "href": k.href} for k in report.links],
            "sections": [
                {
                    "heading": s.heading,
                    "text": s.text,
                    "tables": [
                        {
                            "title": t.title,
                            "columns": list(t.columns),
                            "headers": [t.header(c) for c in t.columns],
                            "rows": list(t.rows),
                        }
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
