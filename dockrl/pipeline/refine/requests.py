"""Requests for a human operator (``dockrl refine --operator human``) and their answers.

:func:`write_request_file` writes ``DIR/requests/iteration-<k>.json``: one
item per requested demonstration, ``id`` ``iteration-<k>-<arm>-<NN>``, the
pose to start from (named components), its workspace coordinates and the
provenance; a take-over item also names the perceived state there and a
picture of the failed path up to that point (``describe`` hook, Fig. 8
style). :func:`assign_recordings` maps the recordings the operator made
(named ``<id>.mcap``) back to arms and requests.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dockrl.errors import PipelineError
from dockrl.io.jsonio import write_json
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.outcomes import EpisodeOutcomes, EpisodePath
from dockrl.pipeline.refine.strategies import TAKEOVER, Request

#: (request, path of the failed episode or None, file stem) -> extra request-file fields
Describe = Callable[[Request, EpisodePath | None, Path], dict[str, Any]]

REQUEST_INSTRUCTIONS = (
    "Place the robot at each requested pose (components named in 'pose_names', metres and "
    "radians; a take-over request is the pose where the policy went wrong, see its "
    "'picture' and 'perceived_state'), tele-operate it to the docking position and record "
    "the run as MCAP with the same topics as the dataset. Name each recording '<id>.mcap'. "
    "Then run the same 'dockrl refine' command again with '--add FILE...' to ingest them "
    "and continue."
)

_ID = re.compile(r"^iteration-(?P<k>\d+)-(?P<arm>[a-z-]+?)-(?P<i>\d+)$")


def request_id(k: int, arm: str, i: int) -> str:
    """The id (and recording stem) of request ``i`` of ``arm`` at iteration ``k``.

    >>> request_id(2, "takeover", 3)
    'iteration-2-takeover-03'
    """
    return f"iteration-{k}-{arm}-{i:02d}"


def write_request_file(
    out: Path,
    pending: dict[str, Any],
    evals: dict[str, EpisodeOutcomes],
    *,
    workspace: Workspace,
    pose_names: tuple[str, ...] | None = None,
    describe: Describe | None = None,
) -> Path:
    """Write ``out/requests/iteration-<k>.json`` for ``pending``; returns its path.

    ``evals``: each arm's evaluation the requests came from (for the failed
    paths); ``describe`` adds fields to an item (e.g. a picture).
    """
    k = int(pending["iteration"])
    ws = workspace
    pose_names = tuple(pose_names or ws.names)
    folder = out / "requests"
    items = []
    for arm, reqs in pending["requests"].items():
        for i, raw in enumerate(reqs):
            req = Request.from_dict(raw)
            item: dict[str, Any] = {
                "id": request_id(k, arm, i),
                "arm": arm,
                "strategy": req.strategy,
                "pose": dict(zip(pose_names, req.pose, strict=True)),
                "start": dict(zip(ws.names, req.start, strict=True)),
                "provenance": req.provenance,
            }
            path = None
            if req.strategy == TAKEOVER:
                path = evals[arm].paths.get(int(req.provenance["episode"]))
            if describe is not None:
                item.update(describe(req, path, folder / item["id"]))
            items.append(item)
    target = folder / f"iteration-{k}.json"
    write_json(
        target,
        {
            "iteration": k,
            "instructions": REQUEST_INSTRUCTIONS,
            "pose_names": list(pose_names),
            "requests": items,
        },
    )
    return target


def assign_recordings(
    files: list[Path], pending: dict[str, Any]
) -> dict[str, list[tuple[Path, int | None]]]:
    """``{arm: [(recording, request index)]}`` from the recordings' names.

    ``iteration-<k>-<arm>-<NN>.mcap`` answers request NN of that arm; with a
    single arm any other name goes to it (no request index). Every arm needs
    at least one recording.
    """
    k = int(pending["iteration"])
    requested = pending["requests"]
    arms = list(requested)
    by_arm: dict[str, list[tuple[Path, int | None]]] = {a: [] for a in arms}
    for f in files:
        m = _ID.match(f.stem)
        if m is None or int(m["k"]) != k:
            if len(arms) == 1:
                by_arm[arms[0]].append((f, None))
                continue
            msg = (
                f"{f}: recordings: name it after its request, iteration-{k}-<arm>-NN.mcap "
                f"(see requests/iteration-{k}.json)"
            )
            raise PipelineError(msg)
        arm, i = m["arm"], int(m["i"])
        if arm not in by_arm:
            msg = f"{f}: recordings: no {arm} demonstrations were requested"
            raise PipelineError(msg)
        if i >= len(requested[arm]):
            msg = f"{f}: recordings: {arm} has only {len(requested[arm])} requests"
            raise PipelineError(msg)
        by_arm[arm].append((f, i))
    for arm, got in by_arm.items():
        if not got:
            msg = (
                f"recordings: {arm}: no recordings for this arm (name them "
                f"{request_id(k, arm, 0)[:-2]}NN.mcap, see requests/iteration-{k}.json)"
            )
            raise PipelineError(msg)
    return by_arm
