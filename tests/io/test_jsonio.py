"""Tests of dockrl.io.jsonio: the one JSON reader and writer, the caller's error class."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from dockrl.errors import DatasetError, HubError, PipelineError
from dockrl.io.jsonio import (
    iter_json_lines,
    parse_json,
    read_json,
    read_json_object,
    read_json_or_none,
    write_json,
)


def test_reads_an_object(tmp_path: Path) -> None:
    path = tmp_path / "ok.json"
    path.write_text('{"a": [1, 2], "b": null}', encoding="utf-8")
    assert read_json_object(path, HubError) == {"a": [1, 2], "b": None}
    assert read_json(path, HubError) == {"a": [1, 2], "b": None}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{", r"bad\.json: line 1: not valid JSON: Expecting property name .* \(column 2\)$"),
        ('{"a": 1,\n}', r"bad\.json: line 2: not valid JSON: "),
        ("[1, 2]", r"bad\.json: top level: expected a JSON object, got list"),
        ("3", r"bad\.json: top level: expected a JSON object, got int"),
    ],
)
def test_bad_files_raise_the_callers_error(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(PipelineError, match=match):
        read_json_object(path, PipelineError)


def test_missing_unreadable_and_undecodable_files(tmp_path: Path) -> None:
    with pytest.raises(HubError, match=r"gone\.json: no such stats file$"):
        read_json(tmp_path / "gone.json", HubError, "stats file")
    with pytest.raises(HubError, match=r"gone\.json: no such info file \(is d a dataset\?\)$"):
        read_json(tmp_path / "gone.json", HubError, "info file", hint="is d a dataset?")
    with pytest.raises(HubError, match=r": cannot read the JSON file: Is a directory$"):
        read_json(tmp_path, HubError)
    path = tmp_path / "latin.json"
    path.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(HubError, match=r"latin\.json: cannot read the JSON file: .*utf-8"):
        read_json_object(path, HubError)


def test_parse_json_of_bytes_already_read() -> None:
    assert parse_json(b'{"a": 1}', "m.json", HubError) == {"a": 1}
    with pytest.raises(HubError, match=r"^m\.json: line 1: not valid JSON"):
        parse_json(b"{", "m.json", HubError)
    with pytest.raises(HubError, match=r"^m\.json: not UTF-8 text"):
        parse_json(b'"\xff"', "m.json", HubError)


def test_read_json_or_none_is_none_for_absent_or_damaged(tmp_path: Path) -> None:
    assert read_json_or_none(tmp_path / "absent.json") is None
    (tmp_path / "half.json").write_text('{"stages": {')
    assert read_json_or_none(tmp_path / "half.json") is None
    assert read_json_or_none(tmp_path) is None  # a directory
    (tmp_path / "ok.json").write_text("[1]")
    assert read_json_or_none(tmp_path / "ok.json") == [1]


def test_json_lines_stream_with_line_numbers(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text('{"a": 1}\n\n[2]\n')
    assert list(iter_json_lines(path, DatasetError)) == [(1, {"a": 1}), (3, [2])]
    path.write_text('{"a": 1}\n{oops\n')
    with pytest.raises(DatasetError, match=r"t\.jsonl: line 2: not valid JSON: [^(]*$"):
        list(iter_json_lines(path, DatasetError))
    with pytest.raises(DatasetError, match=r"no\.jsonl: no such trajectories file$"):
        list(iter_json_lines(tmp_path / "no.jsonl", DatasetError, "trajectories file"))
    with pytest.raises(DatasetError, match=r"cannot read the JSON lines file"):
        list(iter_json_lines(tmp_path, DatasetError))


def test_write_json_is_atomic_and_formats_as_asked(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "out.json"
    write_json(path, {"b": 1, "a": "é"})
    assert path.read_text(encoding="utf-8") == '{\n  "b": 1,\n  "a": "\\u00e9"\n}\n'
    write_json(path, {"b": 1, "a": "é"}, indent=4, sort_keys=True, ensure_ascii=False)
    assert path.read_text(encoding="utf-8") == '{\n    "a": "é",\n    "b": 1\n}\n'
    with pytest.raises(ValueError, match="Out of range float"):
        write_json(path, {"x": math.nan}, allow_nan=False)
    assert json.loads(path.read_text(encoding="utf-8")) == {"a": "é", "b": 1}  # old one kept
    assert sorted(p.name for p in path.parent.iterdir()) == ["out.json"]  # no temporary left
