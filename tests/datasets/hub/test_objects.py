"""The content-addressed object store."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from dockrl.datasets.hub.objects import FileEntry, ObjectStore
from dockrl.errors import HubCorruptError
from dockrl.io.atomic import write_atomic


@pytest.fixture
def store(tmp_path: Path) -> ObjectStore:
    return ObjectStore(tmp_path / "objects", tmp_path / "tmp")


def test_put_stores_once_by_content_read_only(store: ObjectStore, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.write_bytes(b"same")
    b.write_bytes(b"same")
    entry, wrote = store.put(a)
    assert wrote and entry == FileEntry(hashlib.sha256(b"same").hexdigest(), 4)
    assert store.put(b) == (entry, False)
    path = store.path(entry.sha256)
    assert path.parent.name == entry.sha256[:2] and path.name == entry.sha256[2:]
    assert path.read_bytes() == b"same" and path.stat().st_mode & 0o222 == 0
    assert [sha for sha, _ in store.iter_all()] == [entry.sha256]
    assert not any((tmp_path / "tmp").iterdir())


def test_a_truncated_object_is_rewritten_by_the_next_put(
    store: ObjectStore, tmp_path: Path
) -> None:
    src = tmp_path / "a"
    src.write_bytes(b"content")
    entry, _ = store.put(src)
    obj = store.path(entry.sha256)
    obj.chmod(0o644)
    obj.write_bytes(b"cont")
    assert not store.has(entry)
    assert store.put(src) == (entry, True)
    assert store.check(entry, "x") == obj


def test_check_and_copy_name_the_corrupt_object(store: ObjectStore, tmp_path: Path) -> None:
    src = tmp_path / "a"
    src.write_bytes(b"content")
    entry, _ = store.put(src)
    obj = store.path(entry.sha256)
    obj.chmod(0o644)
    obj.write_bytes(b"CONTENT")
    with pytest.raises(
        HubCorruptError, match=rf"{entry.sha256[2:]}: sha256: .*\(used by lab/x@1:a\)"
    ):
        store.check(entry, "lab/x@1:a")
    with pytest.raises(HubCorruptError, match=r"sha256: content hashes to"):
        store.copy_to(entry, tmp_path / "out", "lab/x@1:a", mode=0o644)
    obj.unlink()
    with pytest.raises(HubCorruptError, match=r"object: missing \(needed by w\)"):
        store.check(entry, "w")
    with pytest.raises(HubCorruptError, match=r"object: missing \(needed by w\)"):
        store.copy_to(entry, tmp_path / "out2", "w", mode=0o644)


def test_write_atomic_replaces_whole_files(tmp_path: Path) -> None:
    target = tmp_path / "d" / "ref"
    write_atomic(target, b"one", tmp_path / "tmp")
    write_atomic(target, b"two", tmp_path / "tmp", mode=0o444)
    assert target.read_bytes() == b"two" and target.stat().st_mode & 0o777 == 0o444
    assert not any((tmp_path / "tmp").iterdir())


def test_a_file_changing_during_put_is_refused(
    store: ObjectStore, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import dockrl.datasets.hub.objects as objects
    from dockrl.errors import HubError

    src = tmp_path / "a"
    src.write_bytes(b"after")
    # the first hash saw other content than the copy reads
    monkeypatch.setattr(
        objects, "sha256_file", lambda p: (hashlib.sha256(b"before").hexdigest(), 6)
    )
    with pytest.raises(
        HubError, match=r"a: content: the file changed while it was being committed"
    ):
        store.put(src)
    assert list(store.iter_all()) == [] and not any((tmp_path / "tmp").iterdir())


def test_one_pass_put_of_likely_new_files(store: ObjectStore, tmp_path: Path) -> None:
    a = tmp_path / "a"
    a.write_bytes(b"fresh")
    entry, wrote = store.put(a, likely_stored=False)
    assert wrote and entry == FileEntry(hashlib.sha256(b"fresh").hexdigest(), 5)
    assert store.put(a, likely_stored=False) == (entry, False)  # already there: temp dropped
    assert store.path(entry.sha256).read_bytes() == b"fresh"
    assert not any((tmp_path / "tmp").iterdir())
