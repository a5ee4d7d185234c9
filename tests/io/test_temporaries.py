"""Stale temporaries: a killed writer's ``.NAME.tmp-*`` is removed by the next writer."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.io.temporaries import (
    OWNER_FILE,
    make_temp_dir,
    move_into_place,
    owner_gone,
    remove_stale,
)

ROOT = Path(__file__).resolve().parents[2]
FEATURES = {"observation.state": Feature("float32", (2,), ["x", "y"])}


def _episodes() -> list[tuple[dict[str, np.ndarray], str]]:
    return [({"observation.state": np.zeros((3, 2), np.float32)}, "t")]


def test_a_kill_9_leaves_a_temporary_that_the_next_writer_removes(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    target = tmp_path / "ds"
    code = textwrap.dedent(
        f"""
        import os, signal
        import numpy as np
        from dockrl.datasets.lerobot.info import Feature
        from dockrl.datasets.lerobot.writer import DatasetWriter
        w = DatasetWriter({str(target)!r}, fps=2,
                          features={{"observation.state": Feature("float32", (2,))}})
        w.add_frame({{"observation.state": np.zeros(2, np.float32)}}, "t")
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", code], env=env, check=False)
    assert proc.returncode == -signal.SIGKILL
    left = list(tmp_path.glob(".ds.tmp-*"))
    assert len(left) == 1 and (left[0] / OWNER_FILE).is_file() and not target.exists()
    assert owner_gone(left[0])
    with caplog.at_level(logging.WARNING, logger="dockrl"):
        write_dataset(target, _episodes(), fps=2, features=FEATURES)
    assert not left[0].exists() and list(tmp_path.glob(".ds.tmp-*")) == []
    assert f"removed a stale temporary {left[0]}" in caplog.text
    assert not (target / OWNER_FILE).exists()  # the record never reaches the dataset


def test_live_unknown_and_foreign_temporaries_are_kept(tmp_path: Path) -> None:
    mine = make_temp_dir(tmp_path, "ds")  # this process: alive
    unknown = tmp_path / ".ds.tmp-nopid"  # no owner record: cannot tell
    unknown.mkdir()
    foreign = tmp_path / ".ds.tmp-other"
    foreign.mkdir()
    (foreign / OWNER_FILE).write_text(json.dumps({"pid": 1, "host": "elsewhere"}))
    reused = tmp_path / ".ds.tmp-reused"  # pid alive but a different process (start time)
    reused.mkdir()
    (reused / OWNER_FILE).write_text(
        json.dumps({"pid": os.getpid(), "host": os.uname().nodename, "start": "0"})
    )
    assert remove_stale(tmp_path, "ds") == [reused]
    assert mine.is_dir() and unknown.is_dir() and foreign.is_dir()


def test_hub_verify_and_gc_remove_dead_writers_temporaries(tmp_path: Path) -> None:
    src = write_dataset(tmp_path / "ds", _episodes(), fps=2, features=FEATURES)
    hub = Hub(tmp_path / "hub")
    hub.commit("lab/t", src, message="m")
    tmp = tmp_path / "hub" / "tmp"
    (tmp / "0123.obj").write_bytes(b"half an object")
    (tmp / "4567.checkout").mkdir()
    (tmp / "4567.checkout" / "f").write_bytes(b"x")
    (tmp / "4567.checkout" / "f").chmod(0o444)
    report = Hub(tmp_path / "hub").verify()
    assert report.ok and report.temporaries_removed == 2 and list(tmp.iterdir()) == []
    (tmp / "89ab.src").write_bytes(b"x")
    with hub.lock:  # a writer in flight: verify leaves its temporaries alone
        assert Hub(tmp_path / "hub", lock_timeout=0.1).verify().temporaries_removed == 0
    assert (tmp / "89ab.src").exists()
    assert Hub(tmp_path / "hub").gc().temporaries_removed == 1
    assert list(tmp.iterdir()) == []


def test_hub_checkout_removes_a_stale_checkout_temporary(tmp_path: Path) -> None:
    src = write_dataset(tmp_path / "ds", _episodes(), fps=2, features=FEATURES)
    hub = Hub(tmp_path / "hub")
    hub.commit("lab/t", src, message="m")
    stale = tmp_path / ".out.tmp-deadbeef"
    stale.mkdir()
    (stale / OWNER_FILE).write_text(
        json.dumps({"pid": 2**22 + 12345, "host": os.uname().nodename, "start": None})
    )
    hub.checkout("lab/t", tmp_path / "out")
    assert not stale.exists() and (tmp_path / "out/meta/info.json").is_file()
    assert not (tmp_path / "out" / OWNER_FILE).exists()


def test_move_into_place_replaces_the_target_or_puts_it_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    dest = tmp_path / "out"
    dest.mkdir()
    (dest / "old.txt").write_text("old")
    tmp = make_temp_dir(tmp_path, "out")
    (tmp / "new.txt").write_text("new")
    real_replace = os.replace

    def refuse_the_new_one(src: object, dst: object) -> None:
        if Path(str(src)) == tmp:
            raise OSError(28, "No space left on device")
        real_replace(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "replace", refuse_the_new_one)
    with pytest.raises(OSError, match="No space left"):
        move_into_place(tmp, dest)
    assert [p.name for p in dest.iterdir()] == ["old.txt"]  # put back
    assert {p.name for p in tmp_path.iterdir()} == {"out", tmp.name}
    monkeypatch.undo()
    move_into_place(tmp, dest)
    assert sorted(p.name for p in dest.iterdir()) == ["new.txt"]  # no owner record either
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # the old one is gone
    tmp = make_temp_dir(tmp_path, "file")
    (tmp_path / "file").write_text("a file")
    move_into_place(tmp, tmp_path / "file")
    assert (tmp_path / "file").is_dir()
