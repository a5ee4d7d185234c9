import json
import re

import matplotlib.pyplot as plt
import pytest

from dockrl.errors import ReportError
from dockrl.evaluation.report import (
    Figure,
    Link,
    Report,
    Section,
    Table,
    format_value,
    render_html,
    render_markdown,
    report_to_dict,
    write_report,
)


def _figure(name: str, caption: str) -> Figure:
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [1, 0])
    ax.set_title(caption)
    return Figure.from_matplotlib(fig, name, caption, dpi=40)


def _report() -> Report:
    rows = [
        {"iteration": 0, "revision": "abc123", "success_rate": 0.5, "success_ci": [0.2, 0.8]},
        {"iteration": 1, "revision": "def456", "success_rate": 0.75, "success_ci": [0.4, 0.93]},
    ]
    return Report(
        title="Refine <run>",
        intro="Two iterations.",
        sections=[
            Section(
                "Iterations",
                text="One row per iteration.",
                tables=[Table(["iteration", "revision", "success_rate", "success_ci"], rows)],
                figures=[_figure("success", "success of policy p@abc123 | data abc123")],
            ),
            Section("Failures", figures=[_figure("failures", "failed starts, dataset def456")]),
        ],
        metadata={"seed": 3, "nan": float("nan")},
    )


def test_write_report_makes_three_files_with_rows_and_figures(tmp_path):
    paths = write_report(_report(), tmp_path)
    data = json.loads(paths.json.read_text())
    assert data["title"] == "Refine <run>"
    rows = data["sections"][0]["tables"][0]["rows"]
    assert [r["revision"] for r in rows] == ["abc123", "def456"]
    assert rows[1]["success_ci"] == [0.4, 0.93]
    assert data["metadata"]["nan"] is None  # strict JSON
    figs = [f["name"] for s in data["sections"] for f in s["figures"]]
    assert figs == ["success", "failures"]
    for p in paths.figures:
        assert p.read_bytes().startswith(b"\x89PNG")

    md = paths.markdown.read_text()
    assert "| 1 | def456 | 0.75 | [0.4, 0.93] |" in md
    assert "](figures/success.png)" in md and "p@abc123 \\| data" in md

    page = paths.html.read_text()
    imgs = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(imgs) == 2 and all(s.startswith("data:image/png;base64,") for s in imgs)
    assert not re.search(r'(src|href)="(?!data:)', page)  # nothing external
    assert "<title>Refine &lt;run&gt;</title>" in page
    assert "<td>def456</td>" in page


def test_format_value_cases():
    assert format_value(float("nan")) == "—"
    assert format_value(True) == "yes"
    assert format_value(1234.5678) == "1.23e+03"


def test_markdown_lists_metadata():
    md = render_markdown(Report("t", metadata={"seed": 7}))
    assert "| seed | 7 |" in md


def test_details_are_tables_never_python_reprs():
    meta = {
        "seed": 7,
        "settings": {"demos": 9, "quick": False},
        "stages": {
            "ingested": {"kind": "ingest", "summary": {"episodes": 6, "dropped": {}}},
            "policy": {"kind": "train", "revision": None},
        },
    }
    report = Report("t", metadata=meta)
    md, page = render_markdown(report), render_html(report)
    for text in (md, page):
        assert "{'" not in text and "{}" not in text and "None" not in text
    assert "| demos | 9 |" in md and "| quick | no |" in md
    assert "| name | kind | summary | revision |" in md
    assert "| ingested | ingest | episodes: 6, dropped: — | — |" in md
    cells = page.replace("<wbr>", "")
    assert "<caption>stages</caption>" in page and "<td>episodes: 6, dropped: —</td>" in cells


def test_headers_are_labels_and_links_are_listed():
    table = Table(
        ["success_ci", "mean_steps_success"],
        [{"success_ci": [0.5, 0.7]}],
        labels={"success_ci": "success (95 % CI)"},
    )
    report = Report(
        "t",
        sections=[Section("s", tables=[table])],
        links=[Link("the viewer", "viewer/index.html")],
    )
    md, page = render_markdown(report), render_html(report)
    assert "| success (95 % CI) | mean steps success |" in md
    assert "- [the viewer](viewer/index.html)" in md
    assert '<a href="viewer/index.html">the viewer</a>' in page
    assert "<th>success (95 % CI)</th>" in page
    data = report_to_dict(report)
    assert data["sections"][0]["tables"][0]["headers"][0] == "success (95 % CI)"
    assert data["links"] == [{"text": "the viewer", "href": "viewer/index.html"}]


def test_bad_figures_and_reports_raise(tmp_path):
    with pytest.raises(ReportError, match=r"figure 'a b': name: need letters"):
        Figure("a b", "c", b"\x89PNG\r\n\x1a\n")
    with pytest.raises(ReportError, match=r"figure x: png: not PNG data"):
        Figure("x", "c", b"GIF89a")
    fig = _figure("same", "c")
    dup = Report("dup", sections=[Section("s", figures=[fig, fig])])
    with pytest.raises(ReportError, match=r"figure same: name used twice"):
        write_report(dup, tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ReportError, match=r"file: report: cannot write"):
        write_report(Report("t"), blocker)
