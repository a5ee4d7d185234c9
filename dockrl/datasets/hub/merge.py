"""The hub side of ``dockrl merge``: resolve its inputs, commit the merge with its parents.

:func:`dockrl.datasets.lerobot.merge.merge_datasets` writes the merged dataset
(the format knows nothing of the hub); :func:`resolve_inputs` turns each input
(a directory or a hub ref) into a dataset directory, and :func:`commit_merged`
stores the result with every input revision as a parent.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from dockrl.datasets.hub.model import Revision
from dockrl.datasets.hub.store import Hub, resolve_dataset
from dockrl.errors import HubError

#: An input as (spec as given, dataset directory, its revision or None for a directory).
Input = tuple[str, Path, Revision | None]


def resolve_inputs(specs: Sequence[str], hub: Hub | None) -> list[Input]:
    """Each input as (spec, dataset directory, hub Revision or None for a directory)."""
    out: list[Input] = []
    for spec in specs:
        path = Path(spec).expanduser()
        if path.is_dir():
            out.append((spec, resolve_dataset(path), None))
        elif hub is None:
            msg = f"{spec}: not a directory, and no hub was given to resolve it as a ref"
            raise HubError(msg)
        else:
            rev = hub.resolve(spec)
            out.append((spec, resolve_dataset(rev.spec, hub), rev))
    return out


def commit_merged(
    hub: Hub,
    repo: str,
    merged: Path,
    inputs: Sequence[Input],
    *,
    message: str,
    branch: str = "main",
) -> Revision:
    """Commit ``merged`` to ``repo`` with every input revision as a parent.

    Parents stay within a repo, so an input that is a directory or a
    revision of another repo is first stored in ``repo`` as a root revision
    (branch ``merge-sources``; the hub keeps each file once) and that
    revision is the parent; its origin goes to the merge's ``inputs``. The
    branch's head, if not among the inputs' ancestors, is a parent too.
    """
    parents: list[str] = []
    origins: dict[str, str] = {}
    for k, (spec, path, rev) in enumerate(inputs):
        origins[f"input-{k}"] = rev.spec if rev is not None else str(path.resolve())
        if rev is not None and rev.repo == repo:
            parents.append(rev.id)
            continue
        imported = hub.commit(
            repo,
            path,
            message=f"merge source {spec}",
            branch="merge-sources",
            parents=[],
            stage="merge-source",
            inputs={"source": origins[f"input-{k}"]},
            force=True,
        )
        parents.append(imported.id)
    head = hub.branches(repo).get(branch)
    if head is not None and head not in parents:
        parents.append(head)
    return hub.commit(
        repo,
        merged,
        message=message,
        branch=branch,
        parents=list(dict.fromkeys(parents)),
        stage="merge",
        inputs=origins,
    )
