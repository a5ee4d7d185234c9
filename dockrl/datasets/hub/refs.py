"""A repo's refs (branch heads and tags), moved together in one step.

Each ref is a file ``refs/<kind>/<name>`` holding a revision id. A commit
moves a branch and its tags at once: :func:`move_refs` first writes every
move into one journal file ``refs/pending.json`` (an atomic rename: the
commit point), then rewrites the ref files and removes the journal. Readers
(:func:`read_refs`) lay a journal over the ref files, so a ``kill -9`` at any
point shows the old refs (journal not yet renamed into place) or all the new
ones (journal there, whatever ref files were rewritten); the next move of the
repo finishes a journal left behind (:func:`finish_pending`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path

from dockrl.errors import HubCorruptError
from dockrl.io.atomic import write_atomic
from dockrl.io.jsonio import parse_json

#: The journal of a move in progress, beside ``refs/heads`` and ``refs/tags``.
PENDING = "pending.json"
KINDS = ("heads", "tags")

#: ``{kind: {name: revision id}}``
Moves = Mapping[str, Mapping[str, str]]


def _pending(refs_dir: Path) -> dict[str, dict[str, str]]:
    path = refs_dir / PENDING
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}
    raw = parse_json(data, str(path), HubCorruptError)
    if not isinstance(raw, dict):
        msg = f"{path}: top level: expected a JSON object, got {type(raw).__name__}"
        raise HubCorruptError(msg)
    return {k: {str(n): str(i) for n, i in raw.get(k, {}).items()} for k in KINDS}


def read_refs(refs_dir: Path, kind: str) -> dict[str, str]:
    """``name -> revision id`` of one kind, a pending move's new values included."""
    base = refs_dir / kind
    refs = {}
    if base.is_dir():
        refs = {p.name: p.read_text(encoding="utf-8").strip() for p in sorted(base.iterdir())}
    refs.update(_pending(refs_dir).get(kind, {}))
    return dict(sorted(refs.items()))


def finish_pending(refs_dir: Path, tmp_dir: Path) -> None:
    """Rewrite the ref files a journal names, then drop the journal (idempotent)."""
    for kind, names in _pending(refs_dir).items():
        for name, rev_id in names.items():
            write_atomic(refs_dir / kind / name, f"{rev_id}\n".encode(), tmp_dir)
    (refs_dir / PENDING).unlink(missing_ok=True)


def move_refs(
    refs_dir: Path, moves: Moves, tmp_dir: Path, checkpoint: Callable[[str], None]
) -> None:
    """Move every ref in ``moves`` in one step (call under the hub's lock).

    ``checkpoint("refs")`` runs once the journal is in place (crash tests stop there).
    """
    finish_pending(refs_dir, tmp_dir)  # a move a killed writer left half done
    journal = {k: dict(moves.get(k, {})) for k in KINDS}
    write_atomic(refs_dir / PENDING, json.dumps(journal, sort_keys=True).encode(), tmp_dir)
    checkpoint("refs")
    finish_pending(refs_dir, tmp_dir)
