from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.errors import ConfigError, TopicMapError
from dockrl.io.tomlio import read_toml_file


def test_reads_the_table(tmp_path: Path) -> None:
    path = tmp_path / "a.toml"
    path.write_text('x = 1\n[t]\ny = "z"\n', encoding="utf-8")
    assert read_toml_file(path, "sweep", ConfigError) == {"x": 1, "t": {"y": "z"}}


def test_errors_name_the_file_and_what_it_is(tmp_path: Path) -> None:
    with pytest.raises(TopicMapError, match=r"nope\.toml: no such topic map file$"):
        read_toml_file(tmp_path / "nope.toml", "topic map", TopicMapError)
    with pytest.raises(ConfigError, match=r"d: cannot read the pipeline file: Is a directory"):
        (tmp_path / "d").mkdir()
        read_toml_file(tmp_path / "d", "pipeline", ConfigError)
    bad = tmp_path / "bad.toml"
    bad.write_text("[[x]\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML: "):
        read_toml_file(bad, "sweep", ConfigError)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match=r"bin\.toml: cannot read the sweep file: "):
        read_toml_file(binary, "sweep", ConfigError)
