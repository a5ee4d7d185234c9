"""Tests of the hub's file-system helpers (dockrl/datasets/hub/files.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from dockrl.datasets.hub.files import (
    StagedDataset,
    check_dataset_dir,
    force_rmtree,
    io_errors,
    json_value,
    list_files,
    read_sidecar,
)
from dockrl.datasets.lerobot.info import SIDECAR_PATH
from dockrl.errors import HubError


def _tree(root: Path) -> Path:
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text("{}", encoding="utf-8")
    (root / "data").mkdir()
    (root / "data" / "a.parquet").write_bytes(b"a")
    (root / "data" / "b.tmp").write_bytes(b"b")
    return root


def test_list_files_sorted_posix_and_excluded(tmp_path: Path) -> None:
    src = _tree(tmp_path / "ds")
    assert list_files(src, ()) == ["data/a.parquet", "data/b.tmp", "meta/info.json"]
    assert list_files(src, ["*.tmp"]) == ["data/a.parquet", "meta/info.json"]


def test_read_sidecar_drops_lineage_and_absent_is_none(tmp_path: Path) -> None:
    src = _tree(tmp_path / "ds")
    assert read_sidecar(src) is None
    (src / SIDECAR_PATH).write_text(json.dumps({"actions": ["F"], "lineage": {"x": 1}}))
    assert read_sidecar(src) == {"actions": ["F"]}


def test_read_sidecar_bad_json_and_not_an_object(tmp_path: Path) -> None:
    src = _tree(tmp_path / "ds")
    (src / SIDECAR_PATH).write_text("{not json")
    with pytest.raises(HubError, match=r"dockrl\.json: line 1: not valid JSON"):
        read_sidecar(src)
    (src / SIDECAR_PATH).write_text("[1, 2]")
    with pytest.raises(HubError, match=r"top level: expected a JSON object, got list"):
        read_sidecar(src)


def test_json_value_round_trips_and_names_the_field() -> None:
    assert json_value({"b": (1, 2), "a": 0.5}, "lab/x: params") == {"a": 0.5, "b": [1, 2]}
    with pytest.raises(HubError, match=r"^lab/x: params: not JSON-serializable"):
        json_value({"a": object()}, "lab/x: params")


def test_check_dataset_dir(tmp_path: Path) -> None:
    src = _tree(tmp_path / "ds")
    assert check_dataset_dir(src) == src
    with pytest.raises(HubError, match=r"nope: directory: does not exist"):
        check_dataset_dir(tmp_path / "nope")
    (src / "meta" / "info.json").unlink()
    with pytest.raises(HubError, match=r"ds: meta/info.json: missing, not a LeRobot dataset"):
        check_dataset_dir(src)


def test_force_rmtree_removes_read_only_trees(tmp_path: Path) -> None:
    src = _tree(tmp_path / "ds")
    for path in [*src.rglob("*"), src]:
        path.chmod(0o444 if path.is_file() else 0o555)
    force_rmtree(src)
    assert not src.exists()


def test_io_errors_names_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "missing.txt"
    with pytest.raises(HubError, match=r"missing\.txt: io: No such file"), io_errors(tmp_path):
        missing.read_text(encoding="utf-8")


def test_staged_dataset_lists_files_without_the_sidecar_and_hashes_the_sidecar(
    tmp_path: Path,
) -> None:
    src = _tree(tmp_path / "ds")
    (src / SIDECAR_PATH).write_text(json.dumps({"actions": ["F"], "lineage": {"x": 1}}))
    staged = StagedDataset.check("lab/d", "main", ["v1"], src, {"k": (1, 2)}, ["a"], ["*.tmp"])
    assert staged.paths == ["data/a.parquet", "meta/info.json"]
    assert staged.sidecar == {"actions": ["F"]}
    assert staged.params == {"k": [1, 2]} and staged.inputs == ["a"]
    assert StagedDataset.check("lab/d", "main", (), src, None, None, ()).inputs is None
    tree = staged.tree({})
    (src / SIDECAR_PATH).write_text(json.dumps({"actions": ["B"]}))
    other = StagedDataset.check("lab/d", "main", (), src, None, None, ())
    assert other.tree({}) != tree  # the sidecar's content is in the tree hash


@pytest.mark.parametrize(
    ("repo", "branch", "tags", "params", "message"),
    [
        ("nope", "main", (), None, r"nope: repo: not of the form org/name"),
        ("lab/d", "a b", (), None, r"a b: branch: invalid name"),
        ("lab/d", "main", ("..",), None, r"\.\.: tag: invalid name"),
        ("lab/d", "main", (), {"x": object()}, r"lab/d: params"),
    ],
)
def test_staged_dataset_checks_names_and_params_first(
    tmp_path: Path, repo: str, branch: str, tags: tuple[str, ...], params: Any, message: str
) -> None:
    src = _tree(tmp_path / "ds")
    with pytest.raises(HubError, match=message):
        StagedDataset.check(repo, branch, tags, src, params, None, ())
