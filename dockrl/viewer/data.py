"""What the dataset viewer shows, extracted from a LeRobot v3.0 dataset.

Everything here reads; nothing decodes a video. :func:`dataset_layout`
decides once which features are the state, the action, the reward, the
success flag and the cameras (dockrl's conventions first, then anything a
LeRobot dataset may hold: any float ``observation.*`` vector, an integer or
float ``action``). :func:`episode_record` returns one episode as plain JSON
values — the time axis, each state component, the action, the reward, and
per camera either the video span (the file and the episode's
``from``/``to`` seconds in it) or the image frames (their PNG bytes, handed
to a sink without decoding) — so memory follows one episode, never the
dataset. :func:`ingest_index` finds the ingest report (dropped frames by
reason, sync ages per source file) and :func:`hub_record` the revision and
its history when the dataset came from a hub reference.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.info import DatasetInfo
from dockrl.datasets.lerobot.layout import STATE, STATE_PRESENT, action_index_feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.sidecar import Sidecar
from dockrl.errors import DatasetError, DockrlError, ViewerError
from dockrl.io.jsonio import read_json_object

NDArray = npt.NDArray[Any]

#: Where an ingest report may be, relative to a dataset root ``R``:
#: ``R/meta/ingest-report.json`` (what ``dockrl run`` keeps) or
#: ``R.ingest-report.json`` beside it (``dockrl ingest``'s default).
INGEST_REPORT_IN_DATASET = "meta/ingest-report.json"

#: Hub revisions listed in the viewer's lineage panel at most.
HISTORY_LIMIT = 20


@dataclass(frozen=True)
class Layout:
    """Which features the viewer plots and shows (decided once per dataset)."""

    state_key: str | None
    state_names: list[str]
    action_key: str | None
    action_names: list[str]
    #: Integer actions: the label of each index (``None`` = show the integer).
    action_labels: list[str] | None
    action_discrete: bool
    reward_key: str | None
    success_key: str | None
    #: (feature key, "video" | "image") in ``info.json`` order.
    cameras: list[tuple[str, str]] = field(default_factory=list)
    #: video feature key -> its codec (``info.json``'s ``video.codec``), for messages.
    codecs: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object the page reads (``dataset.layout``)."""
        return {
            "state": {"key": self.state_key, "names": self.state_names},
            "action": {
                "key": self.action_key,
                "names": self.action_names,
                "labels": self.action_labels,
                "discrete": self.action_discrete,
            },
            "reward": self.reward_key,
            "success": self.success_key,
            "cameras": [
                {"key": k, "kind": kind, "codec": self.codecs.get(k)} for k, kind in self.cameras
            ],
        }


def _sidecar(metadata: Mapping[str, Any]) -> Sidecar:
    """The typed sidecar (any version); an unreadable one shows as empty."""
    try:
        return Sidecar.from_dict(metadata)
    except DockrlError:
        return Sidecar()


def _component_names(key: str, names: list[str] | None, size: int) -> list[str]:
    if names is not None and len(names) == size:
        return [str(n) for n in names]
    return [f"{key}[{i}]" for i in range(size)] if size > 1 else [key]


def dataset_layout(info: DatasetInfo, metadata: Mapping[str, Any]) -> Layout:
    """The state / action / reward / success / camera features of a dataset."""
    feats = info.features
    state_key: str | None = None
    if "observation.state" in feats:
        state_key = "observation.state"
    else:
        state_key = next(
            (
                k
                for k, f in feats.items()
                if k.startswith("observation.") and f.dtype.startswith("float") and not f.is_visual
            ),
            None,
        )
    state_names = (
        _component_names(state_key, feats[state_key].names, feats[state_key].shape[0])
        if state_key
        else []
    )
    action_key: str | None = action_index_feature(feats)  # the label when there is one
    if action_key not in feats:
        action_key = None
    action_names: list[str] = []
    action_labels: list[str] | None = None
    discrete = False
    if action_key is not None:
        act = feats[action_key]
        discrete = act.dtype.startswith(("int", "uint")) and act.shape == (1,)
        stored = _sidecar(metadata).action_names
        if discrete and stored:
            action_labels = list(stored)
        elif discrete and act.names is not None and len(act.names) > 1:
            # dockrl's convention: an int64[1] action lists its labels as names.
            action_labels = [str(n) for n in act.names]
        action_names = (
            [action_key] if discrete else _component_names(action_key, act.names, act.shape[0])
        )
    cameras = [(k, "video" if f.is_video else "image") for k, f in feats.items() if f.is_visual]
    codecs = {k: str((f.info or {}).get("video.codec")) for k, f in feats.items() if f.is_video}
    return Layout(
        state_key=state_key,
        state_names=state_names,
        action_key=action_key,
        action_names=action_names,
        action_labels=action_labels,
        action_discrete=discrete,
        reward_key="next.reward" if "next.reward" in feats else None,
        success_key="next.success" if "next.success" in feats else None,
        cameras=cameras,
        codecs=codecs,
    )


def json_floats(values: NDArray) -> list[float | None]:
    """Float values as the shortest decimal that reads back to the same number; NaN → None.

    >>> json_floats(np.array([0.3, np.nan, 2.0], dtype=np.float32))
    [0.3, None, 2.0]
    """
    flat = np.asarray(values).reshape(-1)
    finite = np.isfinite(flat)
    texts = flat.astype(str)
    return [float(t) if ok else None for t, ok in zip(texts, finite, strict=True)]


@dataclass
class IngestIndex:
    """Per-source-file entries of an ingest report (dropped frames, sync ages)."""

    path: Path
    summary: dict[str, Any]
    by_path: dict[str, dict[str, Any]]

    def entry(self, source_file: str | None) -> dict[str, Any] | None:
        """The report entry of a recording, matched by its exact path (else None)."""
        if not source_file:
            return None
        return self.by_path.get(source_file)


def _report_candidates(root: Path, metadata: Mapping[str, Any]) -> list[Path]:
    out = [root / INGEST_REPORT_IN_DATASET, root.parent / f"{root.name}.ingest-report.json"]
    # A discretized / augmented dataset names its source; its ingest report applies.
    run = _sidecar(metadata).runs.get("discretize")
    source = run.get("source") if isinstance(run, dict) else None
    if isinstance(source, str) and source:
        src = Path(source)
        out += [src / INGEST_REPORT_IN_DATASET, src.parent / f"{src.name}.ingest-report.json"]
    return out


def ingest_index(root: Path, metadata: Mapping[str, Any]) -> IngestIndex | None:
    """The ingest report that applies to a dataset, or None when there is none."""
    for path in _report_candidates(root, metadata):
        if not path.is_file():
            continue
        report = read_json_object(path, ViewerError)
        files = report.get("files")
        if not isinstance(files, list):
            msg = f"{path}: files: expected a list of per-file entries"
            raise ViewerError(msg)
        by_path = {str(f.get("path")): f for f in files if isinstance(f, dict)}
        summary = report.get("summary")
        return IngestIndex(path, summary if isinstance(summary, dict) else {}, by_path)
    return None


#: ``sink(camera_key, frame_index, png_bytes) -> URL`` for image-mode frames.
ImageSink = Callable[[str, int, bytes], str]
#: ``source(camera_key, video_path) -> URL`` of an episode's video file.
VideoSource = Callable[[str, Path], str]


def _image_bytes(item: Any, where: str) -> bytes:
    data = item.get("bytes") if isinstance(item, dict) else None
    if not isinstance(data, bytes | bytearray) or not data:
        msg = f"{where}: image has no embedded PNG bytes"
        raise ViewerError(msg)
    return bytes(data)


def episode_record(
    reader: DatasetReader,
    layout: Layout,
    index: int,
    *,
    video_source: VideoSource,
    image_sink: ImageSink,
    ingest: IngestIndex | None = None,
) -> dict[str, Any]:
    """One episode as JSON values (see the module docstring); images go to ``image_sink``."""
    info = reader.info
    ep = reader.episodes[index]
    image_keys = [k for k, kind in layout.cameras if kind == "image"]
    numeric = [
        k
        for k in (layout.state_key, layout.action_key, layout.reward_key, layout.success_key)
        if k is not None
    ]
    has_present = layout.state_key == STATE and STATE_PRESENT in info.features
    present = STATE_PRESENT if has_present else None
    if present is not None:
        numeric.append(present)
    table = reader.episode_table(index, ["timestamp", *numeric, *image_keys])
    data_file = reader.data_file(ep)

    def column(key: str) -> NDArray:
        arr: NDArray = np.asarray(table.column(key).to_numpy(zero_copy_only=False))
        if arr.dtype == object:  # fixed-size lists
            arr = np.stack([np.asarray(v) for v in arr]) if len(arr) else np.empty((0, 1))
        return arr.reshape(len(arr), -1)

    prov = _sidecar(reader.metadata).provenance(index)
    record: dict[str, Any] = {
        "index": ep.index,
        "length": ep.length,
        "task": ep.tasks[0] if ep.tasks else "",
        "t": json_floats(column("timestamp")),
        "state": {},
        "action": None,
        "reward": None,
        "success": None,
        "source_file": prov.source_file,
        "augmented": prov.augmented,
        "transform": prov.transform,
        "origin": prov.origin,
        "cameras": {},
        "ingest": None,
    }
    if layout.state_key:
        state = column(layout.state_key)
        if present is not None:  # an absent component is a gap, not its 0.0 fill
            state = np.where(column(present) == 0.0, np.nan, state.astype(np.float64))
        record["state"] = {
            name: json_floats(state[:, i]) for i, name in enumerate(layout.state_names)
        }
    if layout.action_key:
        act = column(layout.action_key)
        if layout.action_discrete:
            record["action"] = {layout.action_key: [int(v) for v in act[:, 0]]}
        else:
            record["action"] = {
                name: json_floats(act[:, i]) for i, name in enumerate(layout.action_names)
            }
    if layout.reward_key:
        record["reward"] = json_floats(column(layout.reward_key)[:, 0])
    if layout.success_key and ep.length:
        record["success"] = bool(column(layout.success_key)[-1, 0])
    for key, kind in layout.cameras:
        if kind == "video":
            span = ep.videos[key]
            path = reader.video_file(key, span)
            record["cameras"][key] = {
                "kind": "video",
                "src": video_source(key, path),
                "from": float(span["from_timestamp"]),
                "to": float(span["to_timestamp"]),
            }
        else:
            items = table.column(key).to_pylist()
            frames = [
                image_sink(
                    key, k, _image_bytes(item, f"{data_file}: {key}: episode {index} row {k}")
                )
                for k, item in enumerate(items)
            ]
            record["cameras"][key] = {"kind": "image", "frames": frames}
    if ingest is not None:
        entry = ingest.entry(record["source_file"])
        if entry is not None:
            record["ingest"] = {
                "file": entry.get("path"),
                "status": entry.get("status"),
                "frames": entry.get("frames"),
                "dropped": entry.get("dropped") or {},
                "sync_age_s": entry.get("sync_age_s") or {},
                "warnings": entry.get("warnings") or [],
            }
    return record


def episode_summary(record: Mapping[str, Any], fps: float) -> dict[str, Any]:
    """The row of the episode list for one episode record."""
    reward = [r for r in record.get("reward") or [] if r is not None]
    dropped = (record.get("ingest") or {}).get("dropped") or {}
    return {
        "index": record["index"],
        "length": record["length"],
        "seconds": round(record["length"] / fps, 3) if fps else None,
        "task": record["task"],
        "source_file": record["source_file"],
        "augmented": record["augmented"],
        "transform": record["transform"],
        "origin": record["origin"],
        "success": record["success"],
        "reward_sum": float(sum(reward)) if record.get("reward") is not None else None,
        "dropped": int(sum(int(v) for v in dropped.values())),
    }


def hub_record(hub: Hub, ref: str) -> dict[str, Any]:
    """The revision a hub reference resolves to, and its history (newest first)."""
    rev = hub.resolve(ref)
    history = hub.log(rev.spec, limit=HISTORY_LIMIT)
    return {
        "ref": ref,
        "id": rev.id,
        "spec": rev.spec,
        "repo": rev.repo,
        "branch": rev.branch,
        "message": rev.message,
        "stage": rev.stage,
        "time": rev.time,
        "parents": list(rev.parents),
        "history": [
            {
                "short": r.short,
                "branch": r.branch,
                "stage": r.stage,
                "message": r.message,
                "time": r.time,
            }
            for r in history
        ],
    }


def dataset_record(
    reader: DatasetReader, layout: Layout, *, name: str, ingest: IngestIndex | None
) -> dict[str, Any]:
    """The dataset-wide part of the page (the episode list is added by the writer)."""
    info = reader.info
    lineage = _sidecar(reader.metadata).lineage
    return {
        "name": name,
        "fps": info.fps,
        "robot_type": info.robot_type,
        "codebase_version": info.codebase_version,
        "total_episodes": info.total_episodes,
        "total_frames": info.total_frames,
        "tasks": list(reader.tasks),
        "features": {k: f.to_dict() for k, f in info.features.items()},
        "layout": layout.to_dict(),
        "lineage": dict(lineage) if lineage else None,
        "ingest": None
        if ingest is None
        else {"report": str(ingest.path), "summary": ingest.summary},
        "hub": None,
        "episodes": [],
    }


def select_episodes(episodes: Sequence[int] | None, num_episodes: int) -> list[int]:
    """The episodes to show: ``episodes`` in the order given, repeats dropped; None → all.

    >>> select_episodes([3, 0, 3], 9), select_episodes(None, 3)
    ([3, 0], [0, 1, 2])
    """
    if episodes is None:
        return list(range(num_episodes))
    out: list[int] = []
    for i in episodes:
        if not 0 <= i < num_episodes:
            msg = f"episodes: episode {i}: out of range 0..{num_episodes - 1}"
            raise ViewerError(msg)
        if i not in out:
            out.append(i)
    if not out:
        msg = "episodes: no episode selected"
        raise ViewerError(msg)
    return out


def open_reader(root: Path) -> DatasetReader:
    """A reader of the dataset, with errors naming the directory."""
    try:
        return DatasetReader(root)
    except DatasetError:
        raise
    except OSError as err:  # pragma: no cover - permissions and the like
        msg = f"{root}: cannot read dataset ({err})"
        raise ViewerError(msg) from err
