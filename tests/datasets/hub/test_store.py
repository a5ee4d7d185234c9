"""The versioned dataset hub: commits, refs, checkouts, integrity, gc, crashes."""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dockrl.datasets.hub.lock import HubLock
from dockrl.datasets.hub.store import (
    Hub,
    check_repo_name,
    default_root,
    parse_ref,
    resolve_dataset,
)
from dockrl.errors import (
    DatasetError,
    HubCorruptError,
    HubError,
    HubLockError,
    OutputExistsError,
    RevisionNotFoundError,
)
from tests.datasets.hub.support import make_dataset
from tests.lerobot_batch import run_probe_batch


@pytest.fixture
def hub(tmp_path: Path) -> Hub:
    return Hub(tmp_path / "hub", lock_timeout=5.0)


def _files(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _objects(hub: Hub) -> set[str]:
    return {sha for sha, _ in hub.objects.iter_all()}


# --- names and roots ------------------------------------------------------------
def test_default_root_prefers_env_then_xdg(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("DOCKRL_HUB", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert default_root() == tmp_path / "cache" / "dockrl" / "hub"
    monkeypatch.setenv("DOCKRL_HUB", str(tmp_path / "h"))
    assert default_root() == tmp_path / "h"
    assert Hub().root == tmp_path / "h"


@pytest.mark.parametrize("bad", ["dock", "a/b/c", "../x", "a/..", "/abs", "a/b c", ""])
def test_bad_repo_names_are_rejected(bad: str) -> None:
    with pytest.raises(HubError, match="repo: not of the form org/name"):
        check_repo_name(bad)


def test_parse_ref_rejects_empty_revision() -> None:
    with pytest.raises(RevisionNotFoundError, match="lab/d@: revision: empty"):
        parse_ref("lab/d@")


# --- commit and resolve -----------------------------------------------------------
def test_commit_stores_files_and_lineage_and_resolves(hub: Hub, tmp_path: Path) -> None:
    src = make_dataset(tmp_path / "ds")
    rev = hub.commit(
        "lab/dock",
        src,
        message="first demos",
        stage="ingest",
        params={"fps": 10},
        inputs={"rec.mcap": "ab" * 32},
        tags=["v1"],
    )
    manifest = hub.root / "repos" / "lab" / "dock" / "revisions" / f"{rev.id}.json"
    assert hashlib.sha256(manifest.read_bytes()).hexdigest() == rev.id
    assert rev.parents == ()
    assert (rev.stage, rev.params, rev.inputs) == ("ingest", {"fps": 10}, {"rec.mcap": "ab" * 32})
    for spec in (
        "lab/dock",
        "lab/dock@main",
        "lab/dock@v1",
        f"lab/dock@{rev.id}",
        f"lab/dock@{rev.id[:6]}",
    ):
        assert hub.resolve(spec).id == rev.id
    out = hub.checkout("lab/dock@v1", tmp_path / "co")
    original, copied = _files(src), _files(out)
    assert set(copied) == set(original) | {"meta/dockrl.json"}
    assert all(copied[p] == original[p] for p in original)
    lineage = json.loads(copied["meta/dockrl.json"])["lineage"]
    assert lineage == rev.lineage()
    assert lineage["message"] == "first demos" and lineage["dockrl_version"]


def test_existing_sidecar_keys_are_kept_and_old_lineage_replaced(hub: Hub, tmp_path: Path) -> None:
    src = make_dataset(tmp_path / "ds")
    (src / "meta" / "dockrl.json").write_text(json.dumps({"actions": ["F"], "lineage": {"x": 1}}))
    rev = hub.commit("lab/dock", src, message="m")
    meta = json.loads((hub.materialize(rev.spec) / "meta" / "dockrl.json").read_text())
    assert meta["actions"] == ["F"] and meta["lineage"]["message"] == "m"


def test_unchanged_files_are_stored_once(hub: Hub, tmp_path: Path) -> None:
    src = make_dataset(tmp_path / "ds")
    first = hub.commit("lab/dock", src, message="a")
    before = _objects(hub)
    (src / "meta" / "stats.json").write_text("{}")
    second = hub.commit("lab/dock", src, message="b")
    added = _objects(hub) - before
    # the new stats.json and the new meta/dockrl.json (new lineage), nothing else
    assert added == {
        second.files["meta/stats.json"].sha256,
        second.files["meta/dockrl.json"].sha256,
    }
    assert second.parents == (first.id,)
    assert (
        second.files["data/chunk-000/file-000.parquet"]
        == first.files["data/chunk-000/file-000.parquet"]
    )


def test_recommitting_unchanged_content_returns_the_head(hub: Hub, tmp_path: Path) -> None:
    src = make_dataset(tmp_path / "ds")
    first = hub.commit("lab/dock", src, message="a", stage="ingest", params={"k": 1})
    assert (
        hub.commit("lab/dock", src, message="again", stage="ingest", params={"k": 1}).id == first.id
    )
    other = hub.commit("lab/dock", src, message="again", stage="ingest", params={"k": 2})
    assert other.id != first.id and other.parents == (first.id,)
    forced = hub.commit(
        "lab/dock", src, message="x", stage="ingest", params={"k": 2}, allow_empty=True
    )
    assert forced.id != other.id and forced.tree == other.tree == first.tree


def test_log_is_newest_first_and_follows_parents(hub: Hub, tmp_path: Path) -> None:
    ids = []
    for i in range(3):
        ids.append(
            hub.commit("lab/dock", make_dataset(tmp_path / f"d{i}", offset=i), message=str(i)).id
        )
    assert [r.id for r in hub.log("lab/dock")] == ids[::-1]
    assert [r.id for r in hub.log(f"lab/dock@{ids[1]}")] == ids[1::-1]
    assert [r.id for r in hub.log("lab/dock", limit=1)] == ids[-1:]
    hub.create_branch(f"lab/dock@{ids[0]}", "exp")
    side = hub.commit("lab/dock", make_dataset(tmp_path / "s", offset=9), message="s", branch="exp")
    assert side.parents == (ids[0],)
    assert hub.log("lab/dock")[0].id == side.id
    assert hub.refs_by_revision("lab/dock")[side.id] == ["exp"]


def test_explicit_parents_must_keep_the_head_reachable(hub: Hub, tmp_path: Path) -> None:
    a = hub.commit("lab/dock", make_dataset(tmp_path / "a"), message="a")
    b = hub.commit("lab/dock", make_dataset(tmp_path / "b", offset=1), message="b")
    c_src = make_dataset(tmp_path / "c", offset=2)
    with pytest.raises(
        HubError, match=r"lab/dock@main: parents: the head .* would become unreachable"
    ):
        hub.commit("lab/dock", c_src, message="c", parents=[a.id])
    assert hub.branches("lab/dock")["main"] == b.id
    c = hub.commit("lab/dock", c_src, message="c", parents=[a.short, "main"])
    assert c.parents == (a.id, b.id)
    d = hub.commit(
        "lab/dock", make_dataset(tmp_path / "d", offset=3), message="d", parents=[a.id], force=True
    )
    assert d.parents == (a.id,)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("nope/x", r"nope/x: repo: no repo 'nope/x'"),
        ("lab/dock@v9", r"lab/dock@v9: revision: no branch, tag or revision 'v9'"),
        ("lab/dock@deadbeef", r"revision: no branch, tag or revision 'deadbeef'"),
        ("lab/dock@exp", r"revision: no branch, tag or revision 'exp'"),
    ],
)
def test_unknown_refs_raise_naming_them(hub: Hub, tmp_path: Path, spec: str, match: str) -> None:
    hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    with pytest.raises(RevisionNotFoundError, match=match):
        hub.resolve(spec)


def test_ambiguous_prefix_is_an_error(hub: Hub, tmp_path: Path) -> None:
    hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    revs = hub.root / "repos" / "lab" / "dock" / "revisions"
    for tail in "01":
        (revs / f"{'abcd' + tail * 60}.json").write_text("{}")
    with pytest.raises(RevisionNotFoundError, match="prefix 'abcd' is ambiguous"):
        hub.resolve("lab/dock@abcd")


def test_commit_rejects_a_non_dataset_and_leaves_the_hub_unchanged(
    hub: Hub, tmp_path: Path
) -> None:
    first = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "x.txt").write_text("x")
    with pytest.raises(HubError, match=r"plain: meta/info.json: missing, not a LeRobot dataset"):
        hub.commit("lab/dock", tmp_path / "plain", message="bad")
    with pytest.raises(HubError, match=r"missing: directory: does not exist"):
        hub.commit("lab/dock", tmp_path / "missing", message="bad")
    assert hub.branches("lab/dock") == {"main": first.id}


def test_commit_rejects_bad_sidecar_and_params(hub: Hub, tmp_path: Path) -> None:
    src = make_dataset(tmp_path / "ds")
    with pytest.raises(HubError, match=r"lab/dock: params: not JSON-serializable"):
        hub.commit("lab/dock", src, message="m", params={"f": object()})
    (src / "meta" / "dockrl.json").write_text("[1]")
    with pytest.raises(HubError, match=r"meta/dockrl.json: top level: expected a JSON object"):
        hub.commit("lab/dock", src, message="m")
    (src / "meta" / "dockrl.json").write_text("{bad")
    with pytest.raises(HubError, match=r"meta/dockrl.json: line 1: not valid JSON"):
        hub.commit("lab/dock", src, message="m")
    assert hub.repos() == []


def test_tags_never_move(hub: Hub, tmp_path: Path) -> None:
    a = hub.commit("lab/dock", make_dataset(tmp_path / "a"), message="a", tags=["v1"])
    b = hub.commit("lab/dock", make_dataset(tmp_path / "b", offset=1), message="b")
    assert hub.tag("lab/dock@v1", "v1").id == a.id  # re-tagging the same revision is fine
    with pytest.raises(HubError, match=r"lab/dock@v1: tag: already exists \(on " + a.id[:12]):
        hub.tag("lab/dock", "v1")
    with pytest.raises(HubError, match="tag: already exists"):
        hub.commit("lab/dock", make_dataset(tmp_path / "c", offset=2), message="c", tags=["v1"])
    assert hub.branches("lab/dock")["main"] == b.id
    with pytest.raises(HubError, match="bad name: tag: invalid name"):
        hub.tag("lab/dock", "bad name")
    hub.tag("lab/dock", "v2")
    assert hub.tags("lab/dock") == {"v1": a.id, "v2": b.id}


# --- checkouts ----------------------------------------------------------------------
def test_checkout_copies_are_independent_of_the_store(hub: Hub, tmp_path: Path) -> None:
    rev = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    out = hub.checkout(rev.spec, tmp_path / "co")
    (out / "meta" / "info.json").write_text("changed")
    assert hub.verify().ok
    with pytest.raises(OutputExistsError, match=rf"^{out}: already exists \(pass overwrite=True"):
        hub.checkout(rev.spec, out)
    assert (out / "meta" / "info.json").read_text() == "changed"
    (tmp_path / "empty").mkdir()
    assert (hub.checkout(rev.spec, tmp_path / "empty") / "meta" / "info.json").is_file()


def test_checkout_overwrite_replaces_the_destination_only_once_complete(
    hub: Hub, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rev = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    dest = tmp_path / "co"
    dest.mkdir()
    (dest / "stale.txt").write_text("old")
    real_populate = Hub._populate

    def half_then_fail(self: Hub, rev: object, target: Path, **kwargs: object) -> None:
        real_populate(self, rev, target, **kwargs)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Hub, "_populate", half_then_fail)
    with pytest.raises(HubError, match=r"co: io: .*No space left on device"):
        hub.checkout(rev.spec, dest, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["co", "ds", "hub"]  # no temporaries
    assert [p.name for p in dest.iterdir()] == ["stale.txt"]  # nothing lost
    monkeypatch.undo()
    out = hub.checkout(rev.spec, dest, overwrite=True)
    assert out == dest and not (dest / "stale.txt").exists()
    assert json.loads((dest / "meta" / "info.json").read_text()) == json.loads(
        (tmp_path / "ds" / "meta" / "info.json").read_text()
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["co", "ds", "hub"]
    (tmp_path / "afile").write_text("x")  # a file is replaced too
    assert (hub.checkout(rev.spec, tmp_path / "afile", overwrite=True) / "meta").is_dir()


def test_linked_checkout_and_materialize_are_read_only(hub: Hub, tmp_path: Path) -> None:
    rev = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    linked = hub.checkout(rev.spec, tmp_path / "co", link=True)
    info = linked / "meta" / "info.json"
    assert info.stat().st_ino == hub.objects.path(rev.files["meta/info.json"].sha256).stat().st_ino
    cached = hub.materialize("lab/dock")
    assert cached == hub.materialize(rev.spec) == hub.root / "checkouts" / rev.id
    assert not os.access(cached / "meta" / "info.json", os.W_OK) or os.geteuid() == 0
    assert (cached / "meta" / "info.json").stat().st_mode & 0o222 == 0
    assert _files(cached) == _files(linked)


def test_resolve_dataset_accepts_directories_and_refs(hub: Hub, tmp_path: Path) -> None:
    src = make_dataset(tmp_path / "ds")
    rev = hub.commit("lab/dock", src, message="m")
    assert resolve_dataset(src, hub) == src
    assert resolve_dataset("lab/dock@main", hub) == hub.root / "checkouts" / rev.id
    (tmp_path / "plain").mkdir()
    with pytest.raises(DatasetError, match=r"plain: meta/info.json: missing"):
        resolve_dataset(tmp_path / "plain", hub)
    with pytest.raises(DatasetError, match=r"no/such/dir: dataset: no such directory"):
        resolve_dataset("no/such/dir", hub)
    with pytest.raises(RevisionNotFoundError, match="lab/other: repo: no repo"):
        resolve_dataset("lab/other", hub)


# --- integrity and gc ---------------------------------------------------------------
def _corrupt(path: Path, data: bytes) -> None:
    path.chmod(0o644)
    path.write_bytes(data)


def test_corrupt_object_is_named_by_checkout_and_verify(hub: Hub, tmp_path: Path) -> None:
    rev = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    entry = rev.files["meta/stats.json"]
    _corrupt(hub.objects.path(entry.sha256), b"garbage")
    with pytest.raises(
        HubCorruptError,
        match=rf"{entry.sha256[2:]}: sha256: content hashes to .*lab/dock@.*:meta/stats.json",
    ):
        hub.checkout(rev.spec, tmp_path / "co")
    assert not (tmp_path / "co").exists()
    with pytest.raises(HubCorruptError, match=r"meta/stats\.json"):
        hub.materialize(rev.spec)
    report = hub.verify("lab/dock")
    assert not report.ok
    assert len(report.problems) == 1 and "meta/stats.json" in report.problems[0]
    hub.objects.path(entry.sha256).unlink()
    assert "object: missing" in hub.verify().problems[0]


def test_corrupt_manifest_and_dangling_ref_are_reported(hub: Hub, tmp_path: Path) -> None:
    rev = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    manifest = hub.root / "repos" / "lab" / "dock" / "revisions" / f"{rev.id}.json"
    _corrupt(manifest, manifest.read_bytes().replace(b'"m"', b'"n"'))
    with pytest.raises(HubCorruptError, match=rf"{rev.id}.json: sha256: manifest hashes to"):
        hub.resolve("lab/dock")
    manifest.unlink()
    problems = hub.verify().problems
    assert problems == [f"lab/dock: refs/heads/main: missing {rev.id[:12]}"]


def test_verify_of_unknown_repo(hub: Hub) -> None:
    with pytest.raises(RevisionNotFoundError, match=r"lab/none: repo: no repo"):
        hub.verify("lab/none")


def test_gc_removes_only_unreachable_content(hub: Hub, tmp_path: Path) -> None:
    a = hub.commit("lab/dock", make_dataset(tmp_path / "a"), message="a")
    b = hub.commit("lab/dock", make_dataset(tmp_path / "b", offset=5), message="b")
    hub.materialize(b.spec)
    assert hub.gc().objects_removed == 0
    c = hub.commit(
        "lab/dock", make_dataset(tmp_path / "c", offset=7), message="c", parents=[a.id], force=True
    )
    only_b = {e.sha256 for e in b.files.values()} - {
        e.sha256 for r in (a, c) for e in r.files.values()
    }
    freed = sum(hub.objects.path(s).stat().st_size for s in only_b)
    report = hub.gc()
    assert report.objects_removed == len(only_b) > 0
    assert report.revisions_removed == 1 and report.checkouts_removed == 1
    assert report.bytes_freed >= freed
    assert not any(hub.objects.path(s).exists() for s in only_b)
    assert hub.verify().ok
    hub.checkout(f"lab/dock@{a.id}", tmp_path / "co")
    with pytest.raises(RevisionNotFoundError):
        hub.resolve(b.spec)


# --- locking, concurrency, crashes --------------------------------------------------
def test_lock_timeout_names_the_lock_and_holder(hub: Hub, tmp_path: Path) -> None:
    hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="m")
    other = HubLock(hub.root / "lock", timeout=5.0)
    with other:
        slow = Hub(hub.root, lock_timeout=0.2)
        t0 = time.monotonic()
        with pytest.raises(
            HubLockError,
            match=rf"lock: lock: held by another process \(pid {os.getpid()}\) for more than 0.2s",
        ):
            slow.commit("lab/dock", make_dataset(tmp_path / "d2", offset=1), message="blocked")
        assert time.monotonic() - t0 < 3
    assert len(hub.log("lab/dock")) == 1


_COMMITTER = """
import sys
from pathlib import Path
sys.path.insert(0, {tests!r})
import dockrl.datasets.hub.store as hub_module
from dockrl.datasets.hub.store import Hub
from tests.datasets.hub.support import make_dataset
if {pause!r}:  # stop at one checkpoint: write the marker, then wait to be killed
    import os, time
    point, marker = {pause!r}

    def stop(at):
        if at == point:
            Path(marker).write_text(str(os.getpid()), encoding="utf-8")
            time.sleep(600)

    hub_module.checkpoint = stop
hub = Hub({root!r}, lock_timeout=60)
tmp = Path({tmp!r})
for i in range({n}):
    src = make_dataset(tmp / f"{{i}}", offset=float({offset} + i))
    hub.commit("lab/dock", src, message=f"{offset}-{{i}}", tags=[f"t{offset}-{{i}}"])
"""


def _committer(
    hub: Hub, tmp: Path, offset: int, n: int, pause: tuple[str, str] | None = None
) -> subprocess.Popen[bytes]:
    tmp.mkdir(parents=True)
    code = _COMMITTER.format(
        tests=str(Path(__file__).resolve().parents[3]),
        root=str(hub.root),
        tmp=str(tmp),
        n=n,
        offset=offset,
        pause=pause,
    )
    return subprocess.Popen([sys.executable, "-c", code])


def test_two_processes_committing_at_once_lose_nothing(hub: Hub, tmp_path: Path) -> None:
    procs = [_committer(hub, tmp_path / f"p{k}", 100 * k, 4) for k in range(2)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    log = hub.log("lab/dock")
    assert sorted(r.message for r in log) == sorted(
        f"{100 * k}-{i}" for k in range(2) for i in range(4)
    )
    chain = log[::-1]  # oldest first: each revision's parent is the previous one
    assert chain[0].parents == ()
    assert all(r.parents == (prev.id,) for prev, r in itertools.pairwise(chain))
    assert hub.verify().ok


@pytest.mark.parametrize("point", ["objects", "revision", "refs"])
def test_kill_9_mid_commit_leaves_the_hub_consistent(hub: Hub, tmp_path: Path, point: str) -> None:
    """Killed before the refs' journal is in place: the old branch and tags; after:
    the new branch and its tag together (never one without the other)."""
    base = hub.commit("lab/dock", make_dataset(tmp_path / "ds"), message="base", tags=["v0"])
    marker = tmp_path / "paused"
    proc = _committer(hub, tmp_path / "p", 50, 1, pause=(point, str(marker)))
    deadline = time.monotonic() + 60
    while not marker.exists():
        assert proc.poll() is None, "committer exited before pausing"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=10) == -signal.SIGKILL
    head = hub.branches("lab/dock")["main"]
    if point == "refs":  # the journal is the commit point: both moved
        assert head != base.id and hub.tags("lab/dock") == {"t50-0": head, "v0": base.id}
        assert hub.resolve("lab/dock@t50-0").message == "50-0"
    else:
        assert head == base.id and hub.tags("lab/dock") == {"v0": base.id}
    assert hub.verify().ok
    after = Hub(hub.root, lock_timeout=2.0).commit(
        "lab/dock", make_dataset(tmp_path / "n", offset=3), message="next"
    )
    assert after.parents == (head,)
    assert not any((hub.root / "tmp").iterdir())
    assert not (hub.root / "repos" / "lab" / "dock" / "refs" / "pending.json").exists()
    assert (hub.root / "repos/lab/dock/refs/tags" / "t50-0").is_file() == (point == "refs")
    hub.gc()
    assert hub.verify().ok
    done = ["50-0"] if point == "refs" else []
    assert [r.message for r in hub.log("lab/dock")] == ["next", *done, "base"]


# --- the real lerobot reads hub checkouts -------------------------------------------
@pytest.mark.interop
def test_lerobot_loads_hub_checkouts(
    hub: Hub, tmp_path: Path, lerobot_py: str, fixtures_dir: Path
) -> None:
    import numpy as np

    src = fixtures_dir / "lerobot-0.4.4-written" / "video"
    rev = hub.commit("lab/video", src, message="lerobot-written, AV1 video")
    roots = {
        "copy": hub.checkout(rev.spec, tmp_path / "copy"),
        "cache": hub.materialize(rev.spec),
    }
    jobs = [["load", str(root), str(tmp_path / f"out-{name}")] for name, root in roots.items()]
    run_probe_batch(lerobot_py, jobs, tmp_path, timeout=300)
    frames = {}
    for name in roots:
        meta = json.loads((tmp_path / f"out-{name}" / "meta.json").read_text())
        assert (meta["num_frames"], meta["num_episodes"]) == (30, 3)
        frames[name] = np.load(tmp_path / f"out-{name}" / "frames.npz")
    state = frames["copy"]["observation.state"]
    k = frames["copy"]["frame_index"].reshape(-1)
    np.testing.assert_allclose(state[:, 0], 40 - 2.5 * k)
    for name in ("cache",):  # hardlinks to the read-only objects, like checkout --link
        for key in frames["copy"].files:
            np.testing.assert_array_equal(frames[name][key], frames["copy"][key])
    assert hub.verify().ok  # lerobot wrote nothing into the read-only checkouts


def test_recommit_with_the_same_tag_is_idempotent(hub: Hub, tmp_path: Path) -> None:
    src = make_dataset(tmp_path / "ds")
    first = hub.commit("lab/dock", src, message="a", stage="s", tags=["it1"])
    assert hub.commit("lab/dock", src, message="a", stage="s", tags=["it1"]).id == first.id
    with pytest.raises(HubError, match=r"lab/dock@it1: tag: already exists \(on " + first.short):
        hub.commit("lab/dock", src, message="a", stage="other", tags=["it1"])
    assert hub.branches("lab/dock") == {"main": first.id}
    assert [r.id for r in hub.log("lab/dock")] == [first.id]


def test_io_errors_are_one_line_and_leave_the_hub_intact(
    hub: Hub, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno

    from dockrl.datasets.hub.objects import ObjectStore

    src = make_dataset(tmp_path / "ds")
    base = hub.commit("lab/dock", src, message="base")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(HubError, match=r"afile: io: File exists"):
        Hub(tmp_path / "afile").commit("lab/dock", src, message="m")
    with pytest.raises(HubError, match=r"afile: io: "):
        hub.checkout(base.spec, tmp_path / "afile" / "co")
    real_put = ObjectStore.put
    calls = []

    def full_disk(self: ObjectStore, path: Path, **kwargs: bool) -> object:
        calls.append(path)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real_put(self, path, **kwargs)

    monkeypatch.setattr(ObjectStore, "put", full_disk)
    (src / "meta" / "stats.json").write_text('{"changed": 1}')
    with pytest.raises(HubError, match=r"io: No space left on device"):
        hub.commit("lab/dock", src, message="fails")
    monkeypatch.undo()
    assert hub.branches("lab/dock") == {"main": base.id} and hub.verify().ok
    assert hub.commit("lab/dock", src, message="works").parents == (base.id,)


def test_parents_may_be_full_refs_of_the_same_repo(hub: Hub, tmp_path: Path) -> None:
    a = hub.commit("lab/dock", make_dataset(tmp_path / "a"), message="a")
    b = hub.commit(
        "lab/dock", make_dataset(tmp_path / "b", offset=1), message="b", parents=[a.spec]
    )
    assert b.parents == (a.id,)
    other = hub.commit("lab/other", make_dataset(tmp_path / "o"), message="o")
    with pytest.raises(
        HubError, match=rf"lab/other@{other.id}: parents: not a revision of lab/dock"
    ):
        hub.commit(
            "lab/dock", make_dataset(tmp_path / "c", offset=2), message="c", parents=[other.spec]
        )
    with pytest.raises(RevisionNotFoundError, match=r"lab/dock@nope: revision: no branch, tag"):
        hub.commit(
            "lab/dock", make_dataset(tmp_path / "d", offset=3), message="d", parents=["nope"]
        )
    assert hub.branches("lab/dock") == {"main": b.id}
