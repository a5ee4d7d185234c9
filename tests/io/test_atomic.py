"""Tests of dockrl.io.atomic: a file is complete or absent, no temporary is left behind."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.io.atomic import atomic_file, rename_into_place, write_atomic, write_text_atomic


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "report.html"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError, match="boom"), atomic_file(target, "w") as fh:
        fh.write("half of the new")
        raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["report.html"]


def test_the_temporary_is_beside_the_target_until_the_end(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b.csv"
    with atomic_file(target, "w", newline="") as fh:
        fh.write("x\r\n")
        assert not target.exists()
        (tmp,) = target.parent.iterdir()
        assert tmp.name.startswith(".b.csv.") and tmp.name.endswith(".tmp")
    assert target.read_bytes() == b"x\r\n"


def test_write_atomic_replaces_whole_files_via_tmp_dir(tmp_path: Path) -> None:
    target = tmp_path / "d" / "ref"
    write_atomic(target, b"one", tmp_path / "tmp")
    write_atomic(target, b"two", tmp_path / "tmp", mode=0o444, fsync=False)
    assert target.read_bytes() == b"two" and target.stat().st_mode & 0o777 == 0o444
    assert not any((tmp_path / "tmp").iterdir())


def test_rename_into_place_creates_the_parent(tmp_path: Path) -> None:
    src = tmp_path / ".x.tmp"
    src.mkdir()
    (src / "f").write_text("1")
    rename_into_place(src, tmp_path / "deep" / "x")
    assert (tmp_path / "deep" / "x" / "f").read_text() == "1" and not src.exists()
