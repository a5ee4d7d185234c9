"""The refine loop's revisions in a hub: :class:`HubStore`.

Each arm's revisions are committed to a :class:`~dockrl.datasets.hub.store.Hub`
repo: arm ``<arm>`` on branch ``refine-<arm>`` tagged ``<arm>-iteration-<k>``
(with a run prefix when the repo holds an earlier run's names); without a
repo given, :func:`default_repo` names one after the base dataset.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


def default_repo(dataset: str | Path) -> str:
    """``local/<name>`` for a directory, the ref's repo for a hub ref.

    >>> default_repo("lab/dock@v1"), default_repo("/tmp/my demos")
    ('lab/dock', 'local/my-demos')
    """
    path = Path(str(dataset)).expanduser()
    text = str(dataset)
    if not path.is_dir() and re.match(r"^[A-Za-z0-9][\w.-]*/[A-Za-z0-9][\w.-]*(@.*)?$", text):
        return text.partition("@")[0]
    name = re.sub(r"[^A-Za-z0-9._-]+", "-", path.name).strip("-.") or "dataset"
    return f"local/{name}"


@dataclass
class HubStore:
    """Commits refine revisions of each arm to a hub repo (see the module docstring)."""

    hub: Any
    repo: str
    tag_prefix: str = ""

    def commit(
        self, dataset: Path, arm: str, tag: str, parent: str | None, lineage: dict[str, Any]
    ) -> str:
        """Commit ``dataset`` as a child of ``parent``; returns ``org/name@<short id>``."""
        parents = [parent.partition("@")[2] or parent] if parent else None
        rev = self.hub.commit(
            self.repo,
            dataset,
            message=f"refine {arm} {tag}",
            branch=self.branch(arm),
            parents=parents,
            stage="refine",
            params=lineage.get("params"),
            inputs=[Path(p).name for p in lineage.get("inputs", [])],
            tags=[self.tag(arm, tag)],
        )
        return f"{rev.repo}@{rev.short}"

    def branch(self, arm: str, prefix: str | None = None) -> str:
        """The branch ``arm``'s revisions go on (with ``prefix``, default ``tag_prefix``)."""
        return f"{self.tag_prefix if prefix is None else prefix}refine-{arm}"

    def tag(self, arm: str, tag: str, prefix: str | None = None) -> str:
        """The hub tag of ``arm``'s revision ``tag`` (``iteration-<k>``)."""
        return f"{self.tag_prefix if prefix is None else prefix}{arm}-{tag}"

    def names_taken(self, arms: Sequence[str], prefix: str) -> list[str]:
        """The branches and tags of ``repo`` a run with ``prefix`` would write that exist."""
        branches, tags = self.hub.branches(self.repo), self.hub.tags(self.repo)
        taken = [
            f"branch {self.branch(a, prefix)}" for a in arms if self.branch(a, prefix) in branches
        ]
        taken += [
            f"tag {t}"
            for t in tags
            for a in arms
            if t.startswith(self.tag(a, "iteration-", prefix))
        ]
        return taken

    def claim_prefix(self, arms: Sequence[str]) -> str:
        """Give a new run names of its own: ``tag_prefix`` if no branch or tag of a run
        with it exists in ``repo``, else the first free ``<tag_prefix>run<k>-`` (k >= 2),
        so an earlier run on the same repo (``dockrl run`` re-running its refine stage,
        ``--overwrite``, another ``--out``) is never in the way. Sets and returns it."""
        prefix, k = self.tag_prefix, 1
        while self.names_taken(arms, prefix):
            k += 1
            prefix = f"{self.tag_prefix}run{k}-"
        self.tag_prefix = prefix
        return prefix

    def base(self, dataset: Path | str) -> tuple[Path, str]:
        """Resolve the base dataset (directory or hub ref) to (local dir, revision spec).

        A directory is committed to ``repo`` first (the head is reused when
        nothing changed); a ref of another repo is copied into ``repo``.
        """
        from dockrl.datasets.hub.store import resolve_dataset

        text = str(dataset)
        path = Path(text).expanduser()
        if path.is_dir():
            local = resolve_dataset(path, self.hub)
            rev = self.hub.commit(self.repo, local, message="refine base", stage="refine-base")
            return local, f"{rev.repo}@{rev.short}"
        rev = self.hub.resolve(text)
        local = self.hub.materialize(text)
        if rev.repo != self.repo:
            rev = self.hub.commit(self.repo, local, message=f"refine base from {rev.spec}")
        return Path(local), f"{rev.repo}@{rev.short}"
