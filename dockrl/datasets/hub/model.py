"""The hub's names and records: repo / ref syntax, revisions, reports.

Pure data and parsing (no I/O besides the environment for the default
root); :mod:`dockrl.datasets.hub.store` does the storing.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl.datasets.hub.objects import FileEntry, is_sha256
from dockrl.errors import HubError, RevisionNotFoundError

ENV_HUB = "DOCKRL_HUB"
FORMAT = 1
DEFAULT_BRANCH = "main"

#: The longest repo part (org, name), branch or tag: far below a file name's 255 bytes.
MAX_NAME = 100
_NAME = rf"[A-Za-z0-9][A-Za-z0-9._-]{{0,{MAX_NAME - 1}}}"
REPO_RE = re.compile(rf"^{_NAME}/{_NAME}$")
NAME_RE = re.compile(rf"^{_NAME}$")


def default_root() -> Path:
    """The hub directory used when none is given: ``$DOCKRL_HUB`` or the user cache."""
    env = os.environ.get(ENV_HUB)
    if env:
        return Path(env).expanduser()
    cache = os.environ.get("XDG_CACHE_HOME")
    base = Path(cache).expanduser() if cache else Path.home() / ".cache"
    return base / "dockrl" / "hub"


def parse_ref(spec: str) -> tuple[str, str | None]:
    """Split ``org/name[@rev]`` into the repo and the revision part.

    >>> parse_ref("lab/dock@v1")
    ('lab/dock', 'v1')
    >>> parse_ref("lab/dock")
    ('lab/dock', None)
    """
    repo, sep, rev = spec.partition("@")
    check_repo_name(repo)
    if sep and not rev:
        msg = f"{spec}: revision: empty after '@'"
        raise RevisionNotFoundError(msg)
    if len(rev) > MAX_NAME:  # no branch, tag or id is longer (an id is 64)
        msg = f"{_shown(spec)}: revision: longer than {MAX_NAME} characters, no such ref"
        raise RevisionNotFoundError(msg)
    return repo, (rev if sep else None)


def check_repo_name(repo: str) -> str:
    """Return ``repo`` if it is ``org/name`` (letters, digits, ``._-``); else HubError.

    >>> check_repo_name("lab/dock-forward")
    'lab/dock-forward'
    """
    if not REPO_RE.match(repo) or ".." in repo:
        msg = (
            f"{_shown(repo)}: repo: not of the form org/name (letters, digits, '.', '_', '-';"
            f" each part at most {MAX_NAME} characters)"
        )
        raise HubError(msg)
    return repo


def check_name(name: str, kind: str) -> str:
    """Return a branch or tag ``name`` if valid (the repo parts' rule, not a hash); else HubError.

    >>> check_name("v1", "tag")
    'v1'
    """
    if not NAME_RE.match(name) or ".." in name or is_sha256(name):
        msg = (
            f"{_shown(name)}: {kind}: invalid name (letters, digits, '.', '_', '-';"
            f" at most {MAX_NAME} characters; not a hash)"
        )
        raise HubError(msg)
    return name


def _shown(text: str, limit: int = 2 * MAX_NAME) -> str:
    """``text`` cut for an error line (a 3000-character name is not echoed whole)."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}… ({len(text)} characters)"


def canonical_json(obj: Any) -> bytes:
    """The canonical JSON bytes hashed for revision ids.

    >>> canonical_json({"b": 1, "a": [1.5, None]})
    b'{"a":[1.5,null],"b":1}'
    """
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode()


@dataclass(frozen=True)
class Revision:
    """One immutable dataset state of a repo."""

    id: str
    repo: str
    parents: tuple[str, ...]
    message: str
    stage: str | None
    params: dict[str, Any]
    inputs: Any
    dockrl_version: str
    time: str
    branch: str
    tree: str
    files: dict[str, FileEntry] = field(repr=False)

    @property
    def short(self) -> str:
        """The first 12 hex digits of the id."""
        return self.id[:12]

    @property
    def spec(self) -> str:
        """``org/name@<id>``: a reference that always resolves to this revision."""
        return f"{self.repo}@{self.id}"

    @property
    def size(self) -> int:
        """Total bytes of the revision's files."""
        return sum(e.size for e in self.files.values())

    def lineage(self) -> dict[str, Any]:
        """The lineage record (what ``meta/dockrl.json["lineage"]`` holds)."""
        return {
            "repo": self.repo,
            "branch": self.branch,
            "parents": list(self.parents),
            "message": self.message,
            "stage": self.stage,
            "params": self.params,
            "inputs": self.inputs,
            "dockrl_version": self.dockrl_version,
            "time": self.time,
        }

    def to_dict(self, *, files: bool = False) -> dict[str, Any]:
        """A JSON-ready dict (id, lineage, tree; ``files`` on request)."""
        out: dict[str, Any] = {"id": self.id, **self.lineage(), "tree": self.tree}
        out["num_files"] = len(self.files)
        out["size"] = self.size
        if files:
            out["files"] = {p: {"sha256": e.sha256, "size": e.size} for p, e in self.files.items()}
        return out

    @classmethod
    def from_manifest(cls, rev_id: str, data: Mapping[str, Any]) -> Revision:
        """Build from a parsed manifest (KeyError/TypeError on a malformed one)."""
        return cls(
            id=rev_id,
            repo=str(data["repo"]),
            parents=tuple(str(p) for p in data["parents"]),
            message=str(data["message"]),
            stage=data["stage"],
            params=dict(data["params"]),
            inputs=data["inputs"],
            dockrl_version=str(data["dockrl_version"]),
            time=str(data["time"]),
            branch=str(data["branch"]),
            tree=str(data["tree"]),
            files={
                str(p): FileEntry(str(e["sha256"]), int(e["size"]))
                for p, e in data["files"].items()
            },
        )


@dataclass
class VerifyReport:
    """What :meth:`Hub.verify` checked and what it found wrong."""

    revisions: int = 0
    objects: int = 0
    bytes: int = 0
    problems: list[str] = field(default_factory=list)
    #: stale tmp/ entries of dead writers removed on the way (not a problem)
    temporaries_removed: int = 0
    #: what ``gc`` would free (whole-hub verify only): manifests and objects no branch
    #: or tag reaches (e.g. left by killed commits), and their bytes on disk
    unreachable_revisions: int = 0
    unreachable_objects: int = 0
    unreachable_bytes: int = 0

    @property
    def ok(self) -> bool:
        """True when nothing is corrupt or missing."""
        return not self.problems


@dataclass
class GcReport:
    """What :meth:`Hub.gc` removed."""

    objects_removed: int = 0
    revisions_removed: int = 0
    checkouts_removed: int = 0
    bytes_freed: int = 0
    #: stale tmp/ entries of dead writers removed
    temporaries_removed: int = 0


def sha_bytes(data: bytes) -> str:
    """The sha256 hex digest of ``data``.

    >>> sha_bytes(b"abc")[:12]
    'ba7816bf8f01'
    """
    return hashlib.sha256(data).hexdigest()
