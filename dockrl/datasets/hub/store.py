"""The versioned, content-addressed dataset hub (``dockrl hub …``).

A hub is a directory (``--hub DIR``, else ``$DOCKRL_HUB``, else
``$XDG_CACHE_HOME/dockrl/hub`` or ``~/.cache/dockrl/hub``)::

    hub.json                         format marker
    lock                             flock'ed by every writer
    objects/ab/cdef…                 file contents by sha256, read-only
    repos/<org>/<name>/revisions/<id>.json   immutable revision manifests
    repos/<org>/<name>/refs/heads/<branch>   branch head (a revision id)
    repos/<org>/<name>/refs/tags/<tag>       tag (a revision id, never moves)
    checkouts/<id>/                  cached read-only checkouts (materialize)
    tmp/                             in-flight writes (cleaned under the lock)

A revision id is the sha256 of its canonical manifest: every file's path,
sha256 and size, plus the lineage (parents, stage, parameters, input hashes,
dockrl version, time, message). The hub writes the lineage into the stored
``meta/dockrl.json`` under ``"lineage"``. A commit writes objects, then the
manifest, then moves the branch and its tags in one step
(:mod:`dockrl.datasets.hub.refs`), all under the lock: a crash at any point
leaves the previous state or the new one, tags included (at most unreferenced
objects, which ``gc`` removes). Names (repo, branch, tag) are checked before
anything is written.
"""

from __future__ import annotations

import contextlib
import json
import os
import uuid
from collections.abc import Iterable, Iterator, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dockrl import __version__
from dockrl.datasets.hub.files import (
    StagedDataset,
    check_dataset_dir,
    clear_tmp,
    force_rmtree,
    io_errors,
)
from dockrl.datasets.hub.lock import HubLock
from dockrl.datasets.hub.maintenance import HubMaintenance
from dockrl.datasets.hub.model import (
    DEFAULT_BRANCH,
    ENV_HUB,
    FORMAT,
    NAME_RE,
    REPO_RE,
    GcReport,
    Revision,
    VerifyReport,
    canonical_json,
    check_name,
    check_repo_name,
    default_root,
    parse_ref,
    sha_bytes,
)
from dockrl.datasets.hub.objects import FileEntry, ObjectStore, sha256_file
from dockrl.datasets.hub.refs import Moves, move_refs, read_refs
from dockrl.datasets.lerobot.info import INFO_PATH, SIDECAR_PATH
from dockrl.errors import (
    DatasetError,
    HubCorruptError,
    HubError,
    RevisionNotFoundError,
)
from dockrl.io.atomic import rename_into_place, write_atomic
from dockrl.io.jsonio import parse_json
from dockrl.io.oserrors import what_it_is
from dockrl.io.outputs import refuse_existing
from dockrl.io.temporaries import make_temp_dir, move_into_place
from dockrl.progress import Progress, emit

if TYPE_CHECKING:
    from dockrl.datasets.hub.diff import DatasetDiff

MIN_PREFIX = 4


__all__ = [
    "DEFAULT_BRANCH",
    "ENV_HUB",
    "FileEntry",
    "GcReport",
    "Hub",
    "Revision",
    "VerifyReport",
    "check_dataset_dir",
    "check_repo_name",
    "default_root",
    "parse_ref",
    "resolve_dataset",
]


class Hub(HubMaintenance):
    """A local versioned dataset store; see the module docstring for the layout
    (``verify`` and ``gc`` are :mod:`dockrl.datasets.hub.maintenance`'s)."""

    def __init__(self, root: Path | str | None = None, *, lock_timeout: float = 60.0) -> None:
        self.root = Path(root).expanduser() if root is not None else default_root()
        self.lock = HubLock(self.root / "lock", timeout=lock_timeout)
        self.objects = ObjectStore(self.root / "objects", self.root / "tmp")
        #: tmp/ entries of dead writers removed so far (on the first lock, verify, gc)
        self.temporaries_removed = 0

    # --- paths --------------------------------------------------------------
    def _repo_dir(self, repo: str) -> Path:
        return self.root / "repos" / check_repo_name(repo)

    def _rev_path(self, repo: str, rev_id: str) -> Path:
        return self._repo_dir(repo) / "revisions" / f"{rev_id}.json"

    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        """Hold the writer lock; on first entry, init the hub and clear dead writers' tmp/.

        An OSError inside (disk full, permissions) becomes a one-line HubError;
        refs move last, so nothing stored before is affected.
        """
        with io_errors(self.root):
            self.root.mkdir(parents=True, exist_ok=True)
            with self.lock:
                if self.lock.depth == 1:
                    tmp = self.root / "tmp"
                    self.temporaries_removed += clear_tmp(tmp)
                    marker = self.root / "hub.json"
                    if not marker.exists():
                        write_atomic(marker, canonical_json({"format": FORMAT}), tmp)
                yield

    # --- listing ------------------------------------------------------------
    def repos(self) -> list[str]:
        """Every repo in the hub, sorted."""
        base = self.root / "repos"
        if not base.is_dir():
            return []
        return sorted(f"{o.name}/{n.name}" for o in base.iterdir() for n in o.iterdir())

    def _refs(self, repo: str, kind: str) -> dict[str, str]:
        return read_refs(self._repo_dir(repo) / "refs", kind)

    def _move_refs(self, repo: str, moves: Moves) -> None:
        """Move a branch and its tags in one step (:mod:`dockrl.datasets.hub.refs`)."""
        move_refs(self._repo_dir(repo) / "refs", moves, self.root / "tmp", checkpoint)

    def branches(self, repo: str) -> dict[str, str]:
        """Branch name → head revision id."""
        return self._refs(repo, "heads")

    def tags(self, repo: str) -> dict[str, str]:
        """Tag name → revision id."""
        return self._refs(repo, "tags")

    def refs_by_revision(self, repo: str) -> dict[str, list[str]]:
        """Revision id → the branch and tag names pointing at it (tags as ``tag:x``)."""
        out: dict[str, list[str]] = {}
        for name, rev in self.branches(repo).items():
            out.setdefault(rev, []).append(name)
        for name, rev in self.tags(repo).items():
            out.setdefault(rev, []).append(f"tag:{name}")
        return out

    def _revision_ids(self, repo: str) -> list[str]:
        base = self._repo_dir(repo) / "revisions"
        if not base.is_dir():
            return []
        return sorted(p.stem for p in base.glob("*.json"))

    # --- reading revisions --------------------------------------------------
    def load(self, repo: str, rev_id: str) -> Revision:
        """The revision ``rev_id`` of ``repo`` (HubCorruptError if its manifest is bad)."""
        path = self._rev_path(repo, rev_id)
        try:
            raw = path.read_bytes()
        except FileNotFoundError as err:
            msg = f"{repo}@{rev_id}: revision: not found in hub {self.root}"
            raise RevisionNotFoundError(msg) from err
        actual = sha256_file(path)[0]
        if actual != rev_id:
            msg = f"{path}: sha256: manifest hashes to {actual[:12]}…, not its name"
            raise HubCorruptError(msg)
        data = parse_json(raw, str(path), HubCorruptError)
        try:
            return Revision.from_manifest(rev_id, data)
        except (ValueError, KeyError, TypeError, AttributeError) as err:
            msg = f"{path}: manifest: malformed ({err})"
            raise HubCorruptError(msg) from err

    def resolve(self, spec: str) -> Revision:
        """Resolve ``org/name[@branch|@tag|@id|@id-prefix]`` (default branch ``main``)."""
        repo, rev = parse_ref(spec)
        if not self._repo_dir(repo).is_dir():
            msg = f"{spec}: repo: no repo {repo!r} in hub {self.root}"
            raise RevisionNotFoundError(msg)
        return self.load(repo, self._resolve_id(repo, rev or DEFAULT_BRANCH, spec))

    def _resolve_id(self, repo: str, rev: str, spec: str) -> str:
        for kind in ("heads", "tags"):
            if NAME_RE.match(rev) and ".." not in rev:
                found = self._refs(repo, kind).get(rev)
                if found is not None:
                    return found
        lowered = rev.lower()
        if len(lowered) >= MIN_PREFIX and all(c in "0123456789abcdef" for c in lowered):
            matches = [r for r in self._revision_ids(repo) if r.startswith(lowered)]
            if len(matches) == 1:
                return matches[0]
            if len(matches) > 1:
                msg = f"{spec}: revision: prefix {rev!r} is ambiguous ({len(matches)} revisions)"
                raise RevisionNotFoundError(msg)
        msg = f"{spec}: revision: no branch, tag or revision {rev!r} in repo {repo!r}"
        raise RevisionNotFoundError(msg)

    def show(self, ref: str) -> Revision:
        """The revision ``ref`` names (same as :meth:`resolve`)."""
        return self.resolve(ref)

    def log(self, repo_or_ref: str, *, limit: int | None = None) -> list[Revision]:
        """Ancestors of a ref (or of every branch and tag of a repo), newest first."""
        repo, rev = parse_ref(repo_or_ref)
        if rev is not None:
            starts = [self.resolve(repo_or_ref).id]
        else:
            if not self._repo_dir(repo).is_dir():
                msg = f"{repo_or_ref}: repo: no repo {repo!r} in hub {self.root}"
                raise RevisionNotFoundError(msg)
            starts = sorted({*self.branches(repo).values(), *self.tags(repo).values()})
        seen: dict[str, Revision] = {}
        stack = list(starts)
        while stack:
            rev_id = stack.pop()
            if rev_id in seen or not self._rev_path(repo, rev_id).is_file():
                continue
            seen[rev_id] = self.load(repo, rev_id)
            stack.extend(seen[rev_id].parents)
        ordered = sorted(seen.values(), key=lambda r: (r.time, r.id), reverse=True)
        return ordered[:limit] if limit is not None else ordered

    def _is_ancestor(self, repo: str, ancestor: str, of: Iterable[str]) -> bool:
        stack, seen = list(of), set()
        while stack:
            rev_id = stack.pop()
            if rev_id == ancestor:
                return True
            if rev_id in seen or not self._rev_path(repo, rev_id).is_file():
                continue
            seen.add(rev_id)
            stack.extend(self.load(repo, rev_id).parents)
        return False

    # --- writing ------------------------------------------------------------
    def commit(
        self,
        repo: str,
        src_dir: Path | str,
        *,
        message: str,
        branch: str = DEFAULT_BRANCH,
        parents: Sequence[str] | None = None,
        stage: str | None = None,
        params: Mapping[str, Any] | None = None,
        inputs: Mapping[str, str] | Sequence[str] | None = None,
        tags: Sequence[str] = (),
        exclude: Sequence[str] = (),
        allow_empty: bool = False,
        force: bool = False,
        progress: Progress | None = None,
    ) -> Revision:
        """Store ``src_dir`` as a new revision of ``repo`` on ``branch`` and return it.

        ``parents`` (refs or ids within the repo) default to the branch head.
        The branch must then still reach its old head (no revision becomes
        unreachable) unless ``force``. If nothing changed against the head
        (same files, stage, params and inputs) the head is returned instead
        of a new revision, unless ``allow_empty``. ``exclude``: glob patterns
        (``fnmatch``, ``*`` crosses ``/``) of relative paths to leave out.
        """
        staged = StagedDataset.check(repo, branch, tags, Path(src_dir), params, inputs, exclude)
        with self._writing():
            head = self.branches(repo).get(branch)
            parent_ids = self._parents_of(repo, branch, head, parents, force)
            self._check_tags(repo, tags, head)
            files = self._store_files(repo, staged, parent_ids, progress)
            tree = staged.tree(files)
            if head and not allow_empty and parent_ids == [head]:
                prev = self.load(repo, head)
                same = (prev.tree, prev.stage, prev.params, prev.inputs)
                if same == (tree, stage, staged.params, staged.inputs):
                    self._move_refs(repo, {"tags": dict.fromkeys(tags, prev.id)})
                    return prev
            lineage = {
                "repo": repo,
                "branch": branch,
                "parents": parent_ids,
                "message": message,
                "stage": stage,
                "params": staged.params,
                "inputs": staged.inputs,
                "dockrl_version": __version__,
                "time": datetime.now(UTC).isoformat(timespec="microseconds"),
            }
            rev_id = self._write_revision(repo, lineage, files, staged.sidecar, tree, tags)
            self._move_refs(repo, {"heads": {branch: rev_id}, "tags": dict.fromkeys(tags, rev_id)})
            return self.load(repo, rev_id)

    def _parents_of(
        self,
        repo: str,
        branch: str,
        head: str | None,
        parents: Sequence[str] | None,
        force: bool,
    ) -> list[str]:
        """The parent ids of a commit on ``branch`` (default: its head); the head must stay
        reachable from them unless ``force``."""
        if parents is None:
            return [head] if head else []
        parent_ids = [self._parent_id(repo, p) for p in parents]
        for p in parent_ids:
            self.load(repo, p)
        if head and not force and not self._is_ancestor(repo, head, parent_ids):
            msg = (
                f"{repo}@{branch}: parents: the head {head[:12]} is not an ancestor "
                "of the given parents; it would become unreachable (use force)"
            )
            raise HubError(msg)
        return parent_ids

    def _store_files(
        self, repo: str, staged: StagedDataset, parent_ids: list[str], progress: Progress | None
    ) -> dict[str, FileEntry]:
        """Put the staged files into the object store (a file of the first parent's size
        is likely stored already); relative path -> its entry."""
        files: dict[str, FileEntry] = {}
        before = self.load(repo, parent_ids[0]).files if parent_ids else {}
        src, paths = staged.src, staged.paths
        for i, rel in enumerate(paths):
            old = before.get(rel)
            same_size = old is not None and old.size == (src / rel).stat().st_size
            files[rel], _ = self.objects.put(src / rel, likely_stored=same_size)
            emit(progress, "hub", unit="files", done=i + 1, total=len(paths), message=rel)
            if i == 0:
                checkpoint("objects")
        return files

    def _write_revision(
        self,
        repo: str,
        lineage: dict[str, Any],
        files: dict[str, FileEntry],
        sidecar: dict[str, Any] | None,
        tree: str,
        tags: Sequence[str],
    ) -> str:
        """Store the sidecar with its ``lineage`` and the manifest; the new revision id
        (refs not moved yet)."""
        meta = {**(sidecar or {}), "lineage": lineage}
        files = dict(files)
        files[SIDECAR_PATH] = self._put_bytes(
            (json.dumps(meta, indent=2, sort_keys=True) + "\n").encode()
        )
        files = dict(sorted(files.items()))
        manifest = {
            "format": FORMAT,
            **lineage,
            "tree": tree,
            "files": {p: {"sha256": e.sha256, "size": e.size} for p, e in files.items()},
        }
        raw = canonical_json(manifest)
        rev_id = sha_bytes(raw)
        self._check_tags(repo, tags, rev_id)
        write_atomic(self._rev_path(repo, rev_id), raw, self.root / "tmp", mode=0o444)
        checkpoint("revision")
        return rev_id

    def _parent_id(self, repo: str, ref: str) -> str:
        """A parent given as a ref within ``repo`` or as ``org/name@rev`` of the same repo."""
        if "@" in ref:
            other, rev = parse_ref(ref)
            if other != repo:
                msg = f"{ref}: parents: not a revision of {repo} (parents stay within a repo)"
                raise HubError(msg)
            return self._resolve_id(repo, rev or DEFAULT_BRANCH, ref)
        return self._resolve_id(repo, ref, f"{repo}@{ref}")

    def _put_bytes(self, data: bytes) -> FileEntry:
        tmp_dir = self.root / "tmp"
        tmp_dir.mkdir(parents=True, exist_ok=True)
        tmp = tmp_dir / f"{uuid.uuid4().hex}.src"
        try:
            tmp.write_bytes(data)
            entry, _ = self.objects.put(tmp)
        finally:
            tmp.unlink(missing_ok=True)
        return entry

    def _check_tags(self, repo: str, tags: Sequence[str], rev_id: str | None) -> None:
        """HubError if a tag exists on another revision than ``rev_id`` (tags never move).

        Checked first against the branch head (the only existing revision a
        commit can end at), then against the new id before anything refers to it.
        """
        for name in tags:
            existing = self.tags(repo).get(name)
            if existing is not None and existing != rev_id:
                msg = f"{repo}@{name}: tag: already exists (on {existing[:12]})"
                raise HubError(msg)

    def tag(self, ref: str, name: str) -> Revision:
        """Tag the revision ``ref`` as ``name`` (tags never move: HubError if taken)."""
        check_name(name, "tag")
        with self._writing():
            rev = self.resolve(ref)
            existing = self.tags(rev.repo).get(name)
            if existing is not None and existing != rev.id:
                msg = f"{rev.repo}@{name}: tag: already exists (on {existing[:12]})"
                raise HubError(msg)
            self._move_refs(rev.repo, {"tags": {name: rev.id}})
            return rev

    def create_branch(self, ref: str, name: str) -> Revision:
        """Create branch ``name`` at the revision ``ref`` (HubError if it exists)."""
        check_name(name, "branch")
        with self._writing():
            rev = self.resolve(ref)
            if name in self.branches(rev.repo):
                msg = f"{rev.repo}@{name}: branch: already exists"
                raise HubError(msg)
            self._move_refs(rev.repo, {"heads": {name: rev.id}})
            return rev

    # --- checkouts ----------------------------------------------------------
    def _populate(self, rev: Revision, dest: Path, *, link: bool, mode: int) -> None:
        for rel, entry in rev.files.items():
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            what = f"{rev.repo}@{rev.short}:{rel}"
            if link:
                obj = self.objects.check(entry, what)
                try:
                    os.link(obj, target)
                    continue
                except OSError:
                    pass
            self.objects.copy_to(entry, target, what, mode=mode)

    def checkout(
        self, ref: str, dest_dir: Path | str, *, link: bool = False, overwrite: bool = False
    ) -> Path:
        """Write the revision ``ref`` as a plain LeRobot v3.0 directory at ``dest_dir``.

        Files are copies (writable) or, with ``link``, hardlinks to the
        read-only objects (fast, no extra space; replace files, do not edit
        them in place). A non-empty ``dest_dir`` is refused
        (:class:`~dockrl.errors.OutputExistsError`) unless ``overwrite``, and
        one that is or contains the hub always.
        The checkout is written beside it and renamed into place, so
        ``dest_dir`` is the old or the complete new one, never a mix.
        """
        rev = self.resolve(ref)
        dest = refuse_existing(dest_dir, overwrite, inputs=[self.root])
        with io_errors(dest):
            tmp = make_temp_dir(dest.parent, dest.name)  # owner pid inside; stale ones go
            try:
                self._populate(rev, tmp, link=link, mode=0o644)
                move_into_place(tmp, dest)
            finally:
                if tmp.exists():
                    force_rmtree(tmp)
        return dest

    def materialize(self, ref: str) -> Path:
        """A cached read-only checkout of ``ref`` under the hub, for stages to read."""
        rev = self.resolve(ref)
        path = self.root / "checkouts" / rev.id
        if path.is_dir():
            return path
        with self._writing():
            if path.is_dir():
                return path
            tmp = self.root / "tmp" / f"{uuid.uuid4().hex}.checkout"
            tmp.mkdir(parents=True)
            try:
                self._populate(rev, tmp, link=True, mode=0o444)
                rename_into_place(tmp, path)
            finally:
                if tmp.exists():
                    force_rmtree(tmp)
        return path

    # --- comparing ----------------------------------------------------------
    def diff(self, a: str | Path, b: str | Path) -> DatasetDiff:
        """Compare two datasets, each a hub ref ``org/name[@rev]`` or a directory."""
        from dockrl.datasets.hub.diff import diff_datasets

        sides: list[tuple[Path, str, dict[str, FileEntry] | None]] = []
        for spec in (a, b):
            path = Path(spec).expanduser()
            if path.is_dir():
                sides.append((check_dataset_dir(path), str(path), None))
            else:
                rev = self.resolve(str(spec))
                sides.append((self.materialize(rev.spec), f"{rev.repo}@{rev.short}", rev.files))
        (ra, la, fa), (rb, lb, fb) = sides
        return diff_datasets(ra, rb, a_label=la, b_label=lb, a_files=fa, b_files=fb)


def checkpoint(point: str) -> None:
    """A commit's crash-consistency points (``objects`` stored, ``revision``
    written, before the refs move; ``refs``: the branch and tags' journal written,
    before the ref files are rewritten); nothing happens here. Crash tests replace
    this function in their own process to stop a commit there."""
    del point


def resolve_dataset(spec: str | Path, hub: Hub | None = None) -> Path:
    """A dataset directory from a path or a hub reference ``org/name[@rev]``.

    An existing directory wins (it must hold ``meta/info.json``); otherwise
    the spec is resolved in ``hub`` (default: :class:`Hub` ``()``) and
    materialized read-only.
    """
    path = Path(spec).expanduser()
    if path.is_dir():
        if not (path / INFO_PATH).is_file():
            msg = f"{path}: meta/info.json: missing, not a LeRobot dataset"
            raise DatasetError(msg)
        return path
    text = str(spec)
    repo = text.partition("@")[0]
    if path.exists():  # a file, a fifo, a device: say what it is
        msg = f"{text}: dataset: {what_it_is(path) or 'a file'}, not a dataset directory"
        raise DatasetError(msg)
    if not REPO_RE.match(repo):
        msg = f"{text}: dataset: no such directory, and not a hub reference org/name[@rev]"
        raise DatasetError(msg)
    return (hub or Hub()).materialize(text)
