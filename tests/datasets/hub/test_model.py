"""Hub names and records: ref syntax, revision manifests, reports."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from dockrl.datasets.hub.model import (
    Revision,
    VerifyReport,
    canonical_json,
    check_name,
    parse_ref,
)
from dockrl.datasets.hub.objects import FileEntry
from dockrl.datasets.hub.store import Hub
from dockrl.errors import HubCorruptError, HubError

MANIFEST = {
    "repo": "lab/dock",
    "branch": "main",
    "parents": ["a" * 64],
    "message": "m",
    "stage": "augment",
    "params": {"mirror": True},
    "inputs": ["b" * 64],
    "dockrl_version": "0.1.0",
    "time": "2026-01-01T00:00:00+00:00",
    "tree": "c" * 64,
    "files": {"meta/info.json": {"sha256": "d" * 64, "size": 12}},
}


def test_revision_round_trips_its_manifest() -> None:
    rev = Revision.from_manifest("e" * 64, MANIFEST)
    assert rev.short == "e" * 12 and rev.spec == "lab/dock@" + "e" * 64
    assert rev.files == {"meta/info.json": FileEntry("d" * 64, 12)} and rev.size == 12
    out = rev.to_dict(files=True)
    assert out["files"] == MANIFEST["files"] and out["parents"] == MANIFEST["parents"]
    assert {k: out[k] for k in rev.lineage()} == rev.lineage()
    assert "files" not in rev.to_dict()


@pytest.mark.parametrize("name", ["a b", "../x", "-x", "a" * 64, ""])
def test_bad_branch_and_tag_names(name: str) -> None:
    with pytest.raises(HubError, match="branch: invalid name"):
        check_name(name, "branch")


def test_parse_ref_keeps_everything_after_the_first_at() -> None:
    assert parse_ref("lab/d@v1.0") == ("lab/d", "v1.0")


def test_verify_report_ok() -> None:
    assert VerifyReport().ok and not VerifyReport(problems=["x"]).ok


def test_malformed_manifest_is_a_corrupt_hub(tmp_path: Path) -> None:
    hub = Hub(tmp_path / "hub")
    raw = canonical_json({"repo": "lab/dock"})
    rev_id = hashlib.sha256(raw).hexdigest()
    revs = hub.root / "repos" / "lab" / "dock" / "revisions"
    revs.mkdir(parents=True)
    (revs / f"{rev_id}.json").write_bytes(raw)
    with pytest.raises(HubCorruptError, match=rf"{rev_id}.json: manifest: malformed"):
        hub.resolve(f"lab/dock@{rev_id[:8]}")
