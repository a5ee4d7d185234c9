"""The size cap on text inputs (issue 19, item 5): ``--topic-map /dev/zero`` is one line."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app
from dockrl.errors import ConfigError, DatasetError, TopicMapError
from dockrl.io.jsonio import read_json_object
from dockrl.io.textio import read_text_capped
from dockrl.io.tomlio import read_toml_file

ZERO = Path("/dev/zero")


def test_under_the_cap_reads_the_text(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_text("a = 'é'\n", encoding="utf-8")
    assert read_text_capped(path, "topic map", TopicMapError, limit=9) == "a = 'é'\n"
    with pytest.raises(
        TopicMapError, match=r"m.toml: topic map: larger than 8 bytes, not read further"
    ):
        read_text_capped(path, "topic map", TopicMapError, limit=8)


@pytest.mark.skipif(not ZERO.exists(), reason="no /dev/zero on this system")
def test_endless_inputs_stop_at_the_cap() -> None:
    # the TOML reader refuses a device before reading (io.oserrors.what_it_is)
    with pytest.raises(TopicMapError, match=r"/dev/zero: a character device, not a topic map"):
        read_toml_file(ZERO, "topic map", TopicMapError)
    with pytest.raises(DatasetError, match=r"/dev/zero: JSON file: larger than 64 MiB"):
        read_json_object(ZERO, DatasetError)
    with pytest.raises(ConfigError, match=r"/dev/zero: spec: larger than 2 bytes"):
        read_text_capped(ZERO, "spec", ConfigError, limit=2)


@pytest.mark.skipif(not ZERO.exists(), reason="no /dev/zero on this system")
def test_topic_map_dev_zero_is_one_line(tmp_path: Path) -> None:
    rec = tmp_path / "r.mcap"
    rec.write_bytes(b"")
    result = CliRunner().invoke(
        app, ["ingest", str(rec), "--topic-map", str(ZERO), "--out", str(tmp_path / "o")]
    )
    assert result.exit_code != 0
    assert "/dev/zero: a character device, not a topic map file" in str(result.exception)
    assert not (tmp_path / "o").exists()
