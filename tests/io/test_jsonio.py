"""Tests of dockrl.io.jsonio: one JSON object reader, the caller's error class."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.errors import HubError, PipelineError
from dockrl.io.jsonio import read_json_object


def test_reads_an_object(tmp_path: Path) -> None:
    path = tmp_path / "ok.json"
    path.write_text('{"a": [1, 2], "b": null}', encoding="utf-8")
    assert read_json_object(path, HubError) == {"a": [1, 2], "b": None}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{", r"bad\.json: json: cannot parse \("),
        ("[1, 2]", r"bad\.json: top level: expected a JSON object, got list"),
        ("3", r"bad\.json: top level: expected a JSON object, got int"),
    ],
)
def test_bad_files_raise_the_callers_error(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(PipelineError, match=match):
        read_json_object(path, PipelineError)


def test_missing_and_undecodable_files(tmp_path: Path) -> None:
    with pytest.raises(HubError, match=r"gone\.json: json: cannot parse \(.*No such file"):
        read_json_object(tmp_path / "gone.json", HubError)
    path = tmp_path / "latin.json"
    path.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(HubError, match=r"latin\.json: json: cannot parse"):
        read_json_object(path, HubError)
