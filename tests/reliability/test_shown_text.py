"""A recording's strings are shown as the text they are: never Markdown or HTML that
renders, and a bidi control (U+202E right-to-left override) visible, not obeyed."""

from __future__ import annotations

import re
from pathlib import Path

from dockrl.cli import main
from dockrl.evaluation.report import Report, Section, Table, render_html, render_markdown
from dockrl.io.display import BIDI_CONTROLS
from tests.mcap_builders import docking_messages, topic_map_toml, write_ros2

HOSTILE = "*x* [a](javascript:alert(1)) ![i](http://e/x.png) <img src=x onerror=1> `c` ~~s~~"


def test_report_cells_are_text_in_markdown_and_html() -> None:
    table = Table(["name", "value"], [{"name": "task", "value": HOSTILE + " ab\u202edc"}])
    report = Report("t\u202e", sections=[Section("s", tables=[table])])
    md, page = render_markdown(report), render_html(report)
    for bad in (r"<img", r"(?<!\\)\]\(", r"(?<!\\)\*x", r"(?<!\\)`c", r"(?<!\\)~~"):
        assert re.search(bad, md) is None, bad  # only escaped forms remain
    assert "<img src=x" not in page
    assert not any(c in md or c in page for c in BIDI_CONTROLS)
    assert md.count("[U+202E]") == 2 and page.count("[U+202E]") >= 2


def test_a_bidi_override_in_a_recording_is_marked_in_the_viewer(tmp_path: Path) -> None:
    recs = tmp_path / "recs"
    recs.mkdir()
    write_ros2(recs / "a.mcap", docking_messages(4))
    tmap = tmp_path / "map.toml"
    tmap.write_text(topic_map_toml("ros2").replace("dock forward", "dock \u202edrawrof"))
    ds, view = tmp_path / "ds", tmp_path / "v"
    main(["ingest", str(recs), "--topic-map", str(tmap), "--out", str(ds), "--workers", "0"])
    assert "\u202e" in (ds / "meta" / "tasks.parquet").read_bytes().decode("utf-8", "replace")
    main(["view", str(ds), "--out", str(view)])
    page = (view / "index.html").read_text(encoding="utf-8")
    assert "dock [U+202E]drawrof" in page
    assert not any(c in page for c in BIDI_CONTROLS)
