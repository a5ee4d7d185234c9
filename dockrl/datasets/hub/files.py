"""File-system helpers of the hub: the source dataset directory and read-only trees.

What :meth:`dockrl.datasets.hub.store.Hub.commit` reads from the directory it stores
(the file list, the ``meta/dockrl.json`` sidecar without its lineage, JSON
parameters; checked together before the lock by :class:`StagedDataset`), and how
the hub reports OS errors and removes the read-only trees it writes.
"""

from __future__ import annotations

import contextlib
import fnmatch
import json
import os
import shutil
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dockrl.datasets.hub.model import canonical_json, check_name, check_repo_name, sha_bytes
from dockrl.datasets.hub.objects import FileEntry
from dockrl.datasets.lerobot.info import INFO_PATH, SIDECAR_PATH
from dockrl.datasets.lerobot.verify import check_recorded_files
from dockrl.errors import HubError
from dockrl.io.jsonio import read_json_object


def json_value(value: Any, where: str) -> Any:
    """``value`` as plain JSON (canonical round trip); HubError naming ``where`` if it is not."""
    try:
        return json.loads(canonical_json(value))
    except (TypeError, ValueError) as err:
        msg = f"{where}: not JSON-serializable ({err})"
        raise HubError(msg) from err


def list_files(src: Path, exclude: Sequence[str]) -> list[str]:
    """Sorted POSIX paths of the files under ``src``, minus the ``exclude`` glob patterns.

    The hub stores only the dataset: a symlink to a regular file inside ``src``
    is listed (and stored as the file it points to); any other symlink (to
    outside ``src``, to a directory, dangling) and anything that is neither a
    directory nor a regular file (a fifo, a device) is a HubError naming it.
    """
    root = Path(os.path.realpath(src))
    out = []
    for parent, dirs, names in os.walk(src):
        for name in sorted([*dirs, *names]):
            path = Path(parent) / name
            rel = path.relative_to(src).as_posix()
            if any(fnmatch.fnmatchcase(rel, pat) for pat in exclude):
                continue
            if path.is_symlink():
                _check_link(path, root)
            elif path.is_dir():
                continue
            elif not path.is_file():
                msg = f"{path}: not a regular file or directory; the hub stores only those"
                raise HubError(msg)
            if name in names:
                out.append(rel)
    return sorted(out)


def _check_link(path: Path, root: Path) -> None:
    """HubError unless the symlink ``path`` points at a regular file inside ``root``."""
    target = Path(os.path.realpath(path))
    if root not in target.parents:
        msg = f"{path}: a symlink to {target}, outside the dataset; the hub stores only the dataset"
        raise HubError(msg)
    if not target.is_file():
        msg = f"{path}: a symlink to {target}, not a regular file; the hub stores only files"
        raise HubError(msg)


def read_sidecar(src: Path) -> dict[str, Any] | None:
    """``meta/dockrl.json`` of ``src`` without its ``lineage`` (None when absent)."""
    path = src / SIDECAR_PATH
    if not path.is_file():
        return None
    data = read_json_object(path, HubError)
    data.pop("lineage", None)
    return data


def check_dataset_dir(src: Path) -> Path:
    """Return ``src`` if it is a directory with ``meta/info.json``; else HubError."""
    info = src / INFO_PATH
    if not src.is_dir():
        msg = f"{src}: directory: does not exist"
        raise HubError(msg)
    if not info.is_file():
        msg = f"{src}: meta/info.json: missing, not a LeRobot dataset"
        raise HubError(msg)
    return src


@contextlib.contextmanager
def io_errors(where: Path) -> Iterator[None]:
    """Re-raise an OSError as HubError naming the file (or ``where``)."""
    try:
        yield
    except OSError as err:
        name = err.filename if err.filename is not None else where
        msg = f"{name}: io: {err.strerror or err}"
        raise HubError(msg) from err


def force_rmtree(path: Path) -> None:
    """Remove a tree even when its files and directories are read-only."""
    for root, dirs, _ in os.walk(path):
        for d in dirs:
            (Path(root) / d).chmod(0o755)
    path.chmod(0o755)
    shutil.rmtree(path)


def clear_tmp(tmp: Path) -> int:
    """Remove every entry of the hub's ``tmp/`` (call holding the writer lock: they
    belong to dead writers); returns how many were removed."""
    if not tmp.is_dir():
        return 0
    removed = 0
    for child in tmp.iterdir():
        if child.is_dir() and not child.is_symlink():
            force_rmtree(child)
        else:
            child.unlink(missing_ok=True)
        removed += 1
    return removed


@dataclass(frozen=True)
class StagedDataset:
    """A commit's checked inputs, before the hub's lock: the dataset directory, the
    files to store (the sidecar apart), the sidecar without its lineage, and the
    JSON values of ``params`` and ``inputs``."""

    src: Path
    paths: list[str]
    sidecar: dict[str, Any] | None
    params: Any
    inputs: Any

    @classmethod
    def check(
        cls,
        repo: str,
        branch: str,
        tags: Sequence[str],
        src_dir: Path,
        params: Mapping[str, Any] | None,
        inputs: Mapping[str, str] | Sequence[str] | None,
        exclude: Sequence[str],
    ) -> StagedDataset:
        """Names, parameters and files checked before anything is written."""
        check_repo_name(repo)
        check_name(branch, "branch")
        for name in tags:
            check_name(name, "tag")
        src = check_dataset_dir(src_dir)
        params_v = json_value(dict(params or {}), f"{repo}: params")
        if inputs is None or isinstance(inputs, Mapping):
            inputs_v = json_value(dict(inputs) if inputs else None, f"{repo}: inputs")
        else:
            inputs_v = json_value(list(inputs), f"{repo}: inputs")
        paths = list_files(src, exclude)  # refuses links out of the dataset before any read
        sidecar = read_sidecar(src)
        # a file that no longer matches the hash recorded at write time is not stored
        skip = lambda rel: any(fnmatch.fnmatchcase(rel, p) for p in exclude)  # noqa: E731
        check_recorded_files(src, sidecar, skip)
        paths = [p for p in paths if p != SIDECAR_PATH]
        return cls(src, paths, sidecar, params_v, inputs_v)

    def tree(self, files: Mapping[str, FileEntry]) -> str:
        """The content hash of the stored files and the sidecar (lineage apart)."""
        tree_src = {p: [e.sha256, e.size] for p, e in files.items()}
        if self.sidecar is not None:
            tree_src[SIDECAR_PATH] = [sha_bytes(canonical_json(self.sidecar)), -1]
        return sha_bytes(canonical_json(tree_src))
