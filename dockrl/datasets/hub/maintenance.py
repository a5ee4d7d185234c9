"""Verify and garbage-collect a hub: the integrity half of :class:`~dockrl.datasets.hub.store.Hub`.

:class:`HubMaintenance` is a mixin of ``Hub`` (``Hub.verify``, ``Hub.gc``);
it reaches the hub only through :class:`_HubParts`, the few members of
``Hub`` it needs, so this module does not import ``store`` (no cycle).
``verify`` re-hashes manifests and objects and reports problems, never
raising for corruption it finds; ``gc`` removes, under the writer lock, what
no branch or tag reaches (revisions, objects, cached checkouts).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Protocol

from dockrl.datasets.hub.files import clear_tmp, force_rmtree
from dockrl.datasets.hub.lock import HubLock
from dockrl.datasets.hub.model import GcReport, Revision, VerifyReport
from dockrl.datasets.hub.objects import ObjectStore
from dockrl.errors import HubError, HubLockError, RevisionNotFoundError
from dockrl.progress import Progress, emit

__all__ = ["HubMaintenance"]


class _HubParts(Protocol):
    """What of :class:`~dockrl.datasets.hub.store.Hub` verify and gc use."""

    root: Path
    objects: ObjectStore
    temporaries_removed: int

    def repos(self) -> list[str]: ...
    def load(self, repo: str, rev_id: str) -> Revision: ...
    def log(self, repo_or_ref: str, *, limit: int | None = None) -> list[Revision]: ...
    def _repo_dir(self, repo: str) -> Path: ...
    def _rev_path(self, repo: str, rev_id: str) -> Path: ...
    def _refs(self, repo: str, kind: str) -> dict[str, str]: ...
    def _revision_ids(self, repo: str) -> list[str]: ...
    def _writing(self) -> contextlib.AbstractContextManager[None]: ...


class HubMaintenance:
    """``verify`` and ``gc`` of :class:`~dockrl.datasets.hub.store.Hub`."""

    def verify(
        self: _HubParts, repo: str | None = None, *, progress: Progress | None = None
    ) -> VerifyReport:
        """Re-hash every manifest and object (of ``repo`` or of all repos)."""
        report = VerifyReport()
        if (self.root / "tmp").is_dir():
            report.temporaries_removed = _clear_tmp_if_unlocked(self.root)
        repos = [repo] if repo is not None else self.repos()
        if repo is not None and not self._repo_dir(repo).is_dir():
            msg = f"{repo}: repo: no repo {repo!r} in hub {self.root}"
            raise RevisionNotFoundError(msg)
        checked: dict[str, str | None] = {}
        for name in repos:
            ids = set(self._revision_ids(name))
            for kind in ("heads", "tags"):
                for ref, rev_id in self._refs(name, kind).items():
                    if rev_id not in ids:
                        report.problems.append(f"{name}: refs/{kind}/{ref}: missing {rev_id[:12]}")
            revs = sorted(ids)
            for i, rev_id in enumerate(revs):
                try:
                    rev = self.load(name, rev_id)
                except HubError as err:
                    report.problems.append(str(err))
                    continue
                report.revisions += 1
                report.problems.extend(
                    f"{name}@{rev_id[:12]}: parent: missing {p[:12]}"
                    for p in rev.parents
                    if p not in ids
                )
                for rel, entry in rev.files.items():
                    if entry.sha256 not in checked:
                        checked[entry.sha256] = self.objects.problem(entry)
                        if checked[entry.sha256] is None:
                            report.objects += 1
                            report.bytes += entry.size
                    problem = checked[entry.sha256]
                    if problem is not None:
                        report.problems.append(f"{name}@{rev.short}:{rel}: {problem}")
                emit(
                    progress,
                    "hub",
                    unit="revisions",
                    done=i + 1,
                    total=len(revs),
                    message=f"{name}@{rev.short}",
                )
        if repo is None:  # what gc would free (objects may be shared across repos)
            _, lost_revs, lost_objs = _unreachable(self)
            report.unreachable_revisions = len(lost_revs)
            report.unreachable_objects = len(lost_objs)
            report.unreachable_bytes = sum(p.stat().st_size for p in [*lost_revs, *lost_objs])
        return report

    def gc(self: _HubParts) -> GcReport:
        """Remove objects, revisions and checkouts unreachable from any branch or tag."""
        report = GcReport()
        before = self.temporaries_removed
        with self._writing():
            report.temporaries_removed = self.temporaries_removed - before
            keep_revs, revs, objs = _unreachable(self)
            for path in revs:
                report.bytes_freed += path.stat().st_size
                path.unlink()
                report.revisions_removed += 1
            for path in objs:
                report.bytes_freed += path.stat().st_size
                path.unlink()
                report.objects_removed += 1
            checkouts = self.root / "checkouts"
            if checkouts.is_dir():
                for co in checkouts.iterdir():
                    if co.name not in keep_revs:
                        force_rmtree(co)
                        report.checkouts_removed += 1
        return report


def _unreachable(hub: _HubParts) -> tuple[set[str], list[Path], list[Path]]:
    """(ids of the revisions some branch or tag reaches, the manifests and the
    objects no such revision uses): what :meth:`gc` removes."""
    keep_revs: set[str] = set()
    keep_objs: set[str] = set()
    revs: list[Path] = []
    for name in hub.repos():
        reachable = {r.id: r for r in hub.log(name)}
        keep_revs.update(reachable)
        for rev in reachable.values():
            keep_objs.update(e.sha256 for e in rev.files.values())
        revs += [hub._rev_path(name, r) for r in hub._revision_ids(name) if r not in reachable]
    objs = [path for sha, path in hub.objects.iter_all() if sha not in keep_objs]
    return keep_revs, revs, objs


def _clear_tmp_if_unlocked(root: Path) -> int:
    """verify's cleanup: the tmp/ entries, only when no writer holds the lock now."""
    try:
        with HubLock(root / "lock", timeout=0):
            return clear_tmp(root / "tmp")
    except HubLockError:
        return 0
