"""The hub stores only the dataset: nothing a symlink reaches outside it, no fifo.

A symlink to a regular file inside the dataset is stored as the file it points
to (``hub checkout`` writes a regular file); every other symlink, and anything
neither a file nor a directory, is refused with one line before anything is
stored.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dockrl.cli import main
from dockrl.datasets.hub.store import Hub
from tests.datasets.hub.support import make_dataset

SECRET = b"secret outside the dataset\n"


def commit_refused(hub: Path, ds: Path, capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exit_:
        main(["hub", "--hub", str(hub), "commit", str(ds), "--repo", "lab/a", "-m", "m"])
    assert exit_.value.code == 1
    lines = [x for x in capsys.readouterr().err.strip().splitlines() if "━" not in x]
    assert len(lines) == 1, lines
    return lines[0]


def stored_bytes(hub: Path) -> list[bytes]:
    objects = hub / "objects"
    return [p.read_bytes() for p in objects.rglob("*") if p.is_file()] if objects.is_dir() else []


@pytest.mark.parametrize("kind", ["absolute", "relative", "directory", "dangling", "fifo"])
def test_links_out_of_the_dataset_and_special_files_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_bytes(SECRET)
    (tmp_path / "secrets").mkdir()
    ds = make_dataset(tmp_path / "ds")
    bad = ds / "meta" / "x"
    if kind == "absolute":
        bad.symlink_to(secret)
    elif kind == "relative":
        bad.symlink_to(Path("..") / ".." / "secret.txt")
    elif kind == "directory":
        bad.symlink_to(tmp_path / "secrets")
    elif kind == "dangling":
        bad.symlink_to(tmp_path / "nowhere")
    else:
        os.mkfifo(bad)
    hub = tmp_path / "hub"
    line = commit_refused(hub, ds, capsys)
    assert line.startswith(f"dockrl: error: {bad}: ")
    if kind in ("absolute", "relative"):
        assert f"a symlink to {secret}, outside the dataset" in line
    assert not Hub(hub).repos()
    assert SECRET not in stored_bytes(hub)


def test_a_link_to_a_file_inside_is_stored_as_that_file(tmp_path: Path) -> None:
    ds = make_dataset(tmp_path / "ds")
    (ds / "meta" / "alias.json").symlink_to("info.json")
    hub = Hub(tmp_path / "hub")
    rev = hub.commit("lab/a", ds, message="m")
    assert rev.files["meta/alias.json"] == rev.files["meta/info.json"]
    out = hub.checkout(rev.spec, tmp_path / "co")
    alias = out / "meta" / "alias.json"
    assert not alias.is_symlink() and alias.is_file()
    assert alias.read_bytes() == (ds / "meta" / "info.json").read_bytes()
