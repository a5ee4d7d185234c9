"""What killed or failed runs leave behind is found and removed: a sharded ingest
whose parent is killed, a killed or failed view, the unreachable bytes of killed
commits; and a page's files are ordinary outputs (mode from the umask)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import dockrl.datasets.hub.store as store
from dockrl.cli import main
from dockrl.datasets.hub.store import Hub
from tests.datasets.hub.support import make_dataset
from tests.mcap_builders import docking_messages, topic_map_toml, write_ros2


def _descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry.name))
    out: set[int] = set()
    todo = [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.add(child)
            todo.append(child)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited (its parent has not reaped it yet)


def _wait_for(cond: object, what: str, limit: float = 60.0) -> None:
    """Poll ``cond()`` until true (a liveness deadline, not a speed goal)."""
    deadline = time.monotonic() + limit
    while not cond():  # type: ignore[operator]
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
def test_killing_a_sharded_ingest_leaves_no_worker_and_the_next_run_cleans_up(
    tmp_path: Path,
) -> None:
    recs = tmp_path / "recs"
    recs.mkdir()
    for i in range(4):
        write_ros2(recs / f"r{i}.mcap", docking_messages(150))
    tmap = tmp_path / "map.toml"
    tmap.write_text(topic_map_toml("ros2"))
    out = tmp_path / "ds"
    argv = [sys.executable, "-m", "dockrl", "ingest", str(recs), "--topic-map", str(tmap)]
    proc = subprocess.Popen([*argv, "--out", str(out), "--workers", "2"])
    shards = lambda: list(tmp_path.glob(".ds.shards.tmp-*/*"))  # noqa: E731
    _wait_for(lambda: any(p.name.startswith(".shard-") for p in shards()), "no shard started")
    workers = _descendants(proc.pid)
    assert workers, "no worker process"
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=10) == -signal.SIGKILL
    _wait_for(lambda: not any(_alive(p) for p in workers), "workers outlived their parent")
    assert list(tmp_path.glob(".ds.shards.tmp-*"))  # left by the kill ...
    small = tmp_path / "small"  # the next ingest of the same --out, a quick one
    small.mkdir()
    write_ros2(small / "a.mcap", docking_messages(3))
    again = [sys.executable, "-m", "dockrl", "ingest", str(small), "--topic-map", str(tmap)]
    done = subprocess.run([*again, "--out", str(out), "--workers", "0"], check=False)
    assert done.returncode == 0
    assert not list(tmp_path.glob(".ds.shards.tmp-*"))  # ... removed by the next ingest
    assert (out / "meta" / "info.json").is_file()


def test_a_killed_view_leaves_a_temporary_the_next_view_removes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ds = tmp_path / "ds"
    recs = tmp_path / "recs"
    recs.mkdir()
    write_ros2(recs / "a.mcap", docking_messages(5))
    (tmp_path / "map.toml").write_text(topic_map_toml("ros2"))
    main(["ingest", str(recs), "--topic-map", str(tmp_path / "map.toml"), "--out", str(ds)])
    view = tmp_path / "v"
    main(["view", str(ds), "--out", str(view)])
    (view / ".index.html.0a1b2c3d.tmp").write_text("half a page")  # what a kill -9 leaves
    main(["view", str(ds), "--out", str(view)])
    assert sorted(p.name for p in view.iterdir()) == [".dockrl-view", "index.html"]
    umask = os.umask(0o022)
    os.umask(umask)
    assert (view / "index.html").stat().st_mode & 0o777 == 0o666 & ~umask


def test_hub_verify_says_what_gc_would_free(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    hub_dir = tmp_path / "hub"
    hub = Hub(hub_dir)
    hub.commit("lab/a", make_dataset(tmp_path / "a"), message="a")

    class Killed(BaseException):
        pass

    def die(point: str) -> None:
        if point == "revision":
            raise Killed

    with monkeypatch.context() as m:  # a commit stopped after its objects and manifest
        m.setattr(store, "checkpoint", die)
        with pytest.raises(Killed):
            hub.commit("lab/a", make_dataset(tmp_path / "b", offset=7.0), message="b")
    capsys.readouterr()
    main(["hub", "--hub", str(hub_dir), "verify"])
    out = capsys.readouterr().out
    assert "ok: 2 revisions" in out
    line = next(x for x in out.splitlines() if x.startswith("unreachable: "))
    assert " revisions no branch or tag reaches; 'dockrl hub gc' would free " in line
    reported = int(line.rsplit("(", 1)[1].split()[0])
    assert reported > 0
    main(["hub", "--hub", str(hub_dir), "gc"])
    freed = int(capsys.readouterr().out.rsplit("(", 1)[1].split()[0])
    assert freed == reported
    main(["hub", "--hub", str(hub_dir), "verify"])
    assert "unreachable" not in capsys.readouterr().out
