"""The ingest stage: MCAP recordings → one LeRobot v3.0 dataset.

Two passes over the input files (in input order):

1. **scan** (parallel over files, a process pool): open each MCAP, check the
   mapped topics, decode every non-image message, run the as-of sync and
   collect the file's report (episodes, frames, drops, sync ages). Bad files
   fail the run here, before anything is written (or are skipped with
   ``on_error="skip"``). The first image of each camera gives its size.
2. **write**: stream each good file's frames (images decoded) into one
   :class:`~dockrl.datasets.writer.DatasetWriter`, episode by episode. With
   ``workers >= 1`` the decoding runs in worker processes (file *i* on worker
   *i mod N*) while this process encodes, and episodes keep input order, so
   the dataset is identical whatever ``workers``. ``workers=0`` runs
   everything in this process.

The writer is atomic: on any error no dataset appears at ``out``.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import queue as queue_mod
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.mcap_source import McapSource, SourceMessage, decode_image
from dockrl.datasets.sync import EpisodeEnd, SyncedFrame, SyncStats, sync_frames
from dockrl.datasets.topic_map import TopicMap, load_topic_map
from dockrl.errors import DockrlError, EncodingError, PipelineError, SourceError

#: Progress callback: (phase "scan" | "write", files done, files total, path).
Progress = Callable[[str, int, int, str], None]
ON_ERROR = ("fail", "skip")
_QUEUE_FRAMES = 16
#: Encoder preset per codec (SVT-AV1 presets are numbers, x264's names).
CODEC_PRESETS: dict[str, int | str] = {"libsvtav1": 12, "libx264": "veryfast"}


@dataclass
class FileScan:
    """The scan of one input file (picklable, crosses process boundaries)."""

    path: str
    stats: dict[str, Any] = field(default_factory=dict)
    shapes: dict[str, tuple[int, int, int]] = field(default_factory=dict)
    error: DockrlError | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True)
class IngestResult:
    """Where ``ingest`` wrote the dataset and the report, and the report itself."""

    dataset: Path
    report_path: Path
    report: dict[str, Any]


def expand_inputs(inputs: Sequence[str | Path]) -> list[Path]:
    """Files as given, directories as their ``*.mcap`` files (sorted, recursive)."""
    out: list[Path] = []
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            found = sorted(p for p in path.rglob("*.mcap") if p.is_file())
            if not found:
                msg = f"{path}: directory holds no .mcap file"
                raise SourceError(msg)
            out.extend(found)
        elif path.is_file():
            out.append(path)
        else:
            msg = f"{path}: no such file or directory"
            raise SourceError(msg)
    if not out:
        msg = "inputs: no MCAP file given"
        raise SourceError(msg)
    dupes = [p for p, n in Counter(p.resolve() for p in out).items() if n > 1]
    if dupes:
        msg = f"{dupes[0]}: given more than once"
        raise SourceError(msg)
    return out


def _open(path: str, tmap: TopicMap) -> McapSource:
    src = McapSource(path)
    try:
        src.require_topics(tmap.topics())
    except BaseException:
        src.close()
        raise
    return src


def _mp_context() -> Any:
    """``fork`` where available (fast start, no re-import of ``__main__``), else ``spawn``.

    Worker processes start before the writer opens any encoder, so no
    encoder thread is forked.
    """
    methods = mp.get_all_start_methods()
    return mp.get_context("fork" if "fork" in methods else "spawn")


class _ImageCache:
    """Decode each camera message once, check the size against the dataset's."""

    def __init__(self, shapes: dict[str, tuple[int, int, int]] | None) -> None:
        self.shapes = shapes
        self.last: dict[str, tuple[SourceMessage, NDArray[np.uint8]]] = {}

    def get(self, name: str, msg: SourceMessage) -> NDArray[np.uint8]:
        hit = self.last.get(name)
        if hit is not None and hit[0] is msg:
            return hit[1]
        img = decode_image(msg)
        if self.shapes is not None and img.shape != self.shapes[name]:
            msg_ = (
                f"{msg.path}: topic {msg.topic}: image size {list(img.shape)} at log_time "
                f"{msg.log_time} differs from the dataset's {list(self.shapes[name])}"
            )
            raise EncodingError(msg_)
        self.last[name] = (msg, img)
        return img


def scan_file(path: str, tmap: TopicMap) -> FileScan:
    """Validate one file completely except image pixels (first one per camera)."""
    scan = FileScan(path)
    stats = SyncStats()
    try:
        with _open(path, tmap) as src:
            cache = _ImageCache(None)
            for event in sync_frames(src.iter_messages(tmap.topics()), tmap, path, stats):
                if isinstance(event, SyncedFrame):
                    for name, msg in event.images.items():
                        if name not in scan.shapes:
                            img = cache.get(name, msg)
                            scan.shapes[name] = (img.shape[0], img.shape[1], img.shape[2])
    except DockrlError as err:
        scan.error = err
    scan.stats = stats.to_dict()
    return scan


def frame_dict(frame: SyncedFrame, tmap: TopicMap, images: _ImageCache) -> dict[str, Any]:
    """The writer's frame of a synced frame (decodes the camera images)."""
    out: dict[str, Any] = {
        "observation.state": frame.state,
        "action": frame.action,
        "next.reward": np.array([frame.reward], dtype=np.float32),
        "next.done": np.array([frame.done], dtype=np.bool_),
    }
    if tmap.success is not None:
        out["next.success"] = np.array([frame.success], dtype=np.bool_)
    for cam in tmap.cameras:
        out[cam.key] = images.get(cam.name, frame.images[cam.name])
    return out


Event = tuple[str, Any]


def iter_file_events(
    path: str, tmap: TopicMap, shapes: dict[str, tuple[int, int, int]]
) -> Iterator[Event]:
    """``("frame", (frame dict, task))`` and ``("end", EpisodeEnd)`` of one file."""
    images = _ImageCache(shapes)
    with _open(path, tmap) as src:
        for event in sync_frames(src.iter_messages(tmap.topics()), tmap, path):
            if isinstance(event, EpisodeEnd):
                yield "end", event
            else:
                yield "frame", (frame_dict(event, tmap, images), event.task)


def _producer(
    jobs: list[tuple[int, str]],
    tmap: TopicMap,
    shapes: dict[str, tuple[int, int, int]],
    out: Any,
) -> None:
    """Worker process: stream the events of its files into ``out`` (a bounded queue)."""
    for index, path in jobs:
        try:
            for kind, payload in iter_file_events(path, tmap, shapes):
                out.put((index, kind, payload))
            out.put((index, "done", None))
        except DockrlError as err:
            out.put((index, "error", err))
            return
        except Exception as err:  # a bug must still reach the parent
            out.put((index, "error", PipelineError(f"{path}: worker failed: {err!r}")))
            return


class _Workers:
    """N producer processes; file i's events come from worker i mod N, in order."""

    def __init__(
        self,
        paths: list[str],
        tmap: TopicMap,
        shapes: dict[str, tuple[int, int, int]],
        n: int,
    ) -> None:
        ctx = _mp_context()
        self.n = max(1, min(n, len(paths)))
        self.queues = [ctx.Queue(maxsize=_QUEUE_FRAMES) for _ in range(self.n)]
        self.procs = []
        for k in range(self.n):
            jobs = [(i, p) for i, p in enumerate(paths) if i % self.n == k]
            proc = ctx.Process(
                target=_producer, args=(jobs, tmap, shapes, self.queues[k]), daemon=True
            )
            proc.start()
            self.procs.append(proc)

    def events(self, index: int) -> Iterator[Event]:
        q = self.queues[index % self.n]
        proc = self.procs[index % self.n]
        while True:
            try:
                got, kind, payload = q.get(timeout=1.0)
            except queue_mod.Empty:
                if not proc.is_alive() and q.empty():
                    msg = f"ingest worker {index % self.n} died (exit code {proc.exitcode})"
                    raise PipelineError(msg) from None
                continue
            if got != index:  # pragma: no cover - protocol invariant
                msg = f"ingest worker sent file {got} while file {index} was expected"
                raise PipelineError(msg)
            if kind == "done":
                return
            if kind == "error":
                raise payload
            yield kind, payload

    def close(self) -> None:
        for proc in self.procs:
            if proc.is_alive():
                proc.terminate()
            proc.join(timeout=5)
        for q in self.queues:
            q.close()
            q.cancel_join_thread()


def _scan_all(
    paths: list[str], tmap: TopicMap, workers: int, progress: Progress | None
) -> list[FileScan]:
    total = len(paths)
    if workers <= 1 or total == 1:
        scans = []
        for i, p in enumerate(paths):
            scans.append(scan_file(p, tmap))
            if progress is not None:
                progress("scan", i + 1, total, p)
        return scans
    ctx = _mp_context()
    with ProcessPoolExecutor(max_workers=min(workers, total), mp_context=ctx) as pool:
        futures = [pool.submit(scan_file, p, tmap) for p in paths]
        scans = []
        for i, fut in enumerate(futures):
            scans.append(fut.result())
            if progress is not None:
                progress("scan", i + 1, total, paths[i])
        return scans


def _features(
    tmap: TopicMap, shapes: dict[str, tuple[int, int, int]], image_mode: bool
) -> dict[str, Any]:
    from dockrl.datasets.info import Feature

    act = tmap.action
    feats: dict[str, Feature] = {
        "observation.state": Feature("float32", (len(tmap.state.names),), list(tmap.state.names)),
        "action": Feature("float32", (len(act.names),), list(act.names))
        if act.vector
        else Feature("int64", (1,), list(act.names)),
        "next.reward": Feature("float32", (1,)),
        "next.done": Feature("bool", (1,)),
    }
    if tmap.success is not None:
        feats["next.success"] = Feature("bool", (1,))
    for cam in tmap.cameras:
        feats[cam.key] = Feature(
            "image" if image_mode else "video", shapes[cam.name], ["height", "width", "channels"]
        )
    return feats


def _check_shapes(scans: list[FileScan], tmap: TopicMap) -> dict[str, tuple[int, int, int]]:
    """The image size of every camera; a file disagreeing with the first gets an error."""
    ref: dict[str, tuple[tuple[int, int, int], str]] = {}
    for scan in scans:
        if not scan.ok:
            continue
        for cam in tmap.cameras:
            shape = scan.shapes.get(cam.name)
            if shape is None:
                continue
            if cam.name not in ref:
                ref[cam.name] = (shape, scan.path)
            elif shape != ref[cam.name][0]:
                first_shape, first = ref[cam.name]
                msg = (
                    f"{scan.path}: topic {cam.topic}: image size {list(shape)} differs from "
                    f"{list(first_shape)} in {first}"
                )
                scan.error = EncodingError(msg)
                break
    return {name: shape for name, (shape, _) in ref.items()}


def _file_report(scan: FileScan, episodes: list[int]) -> dict[str, Any]:
    entry: dict[str, Any] = {"path": scan.path, "status": "ok" if scan.ok else "skipped"}
    entry.update(scan.stats)
    if not scan.ok:
        entry["error"] = str(scan.error)
        entry["episodes"] = 0
        entry["frames"] = 0
    entry["episode_indices"] = episodes
    return entry


def _summary(files: list[dict[str, Any]]) -> dict[str, Any]:
    dropped: Counter[str] = Counter()
    for f in files:
        dropped.update(f.get("dropped", {}))
    return {
        "files": len(files),
        "files_ok": sum(f["status"] == "ok" for f in files),
        "files_skipped": sum(f["status"] != "ok" for f in files),
        "episodes": sum(f["episodes"] for f in files),
        "frames": sum(f["frames"] for f in files),
        "dropped": dict(sorted(dropped.items())),
    }


def default_report_path(out: Path) -> Path:
    """``DIR.ingest-report.json`` beside the dataset directory."""
    return out.parent / f"{out.name}.ingest-report.json"


def ingest(
    inputs: Sequence[str | Path],
    topic_map: TopicMap | str | Path,
    out: str | Path,
    *,
    workers: int = 1,
    on_error: str = "fail",
    report_path: str | Path | None = None,
    video_codec: str = "libsvtav1",
    image_mode: bool = False,
    overwrite: bool = False,
    progress: Progress | None = None,
) -> IngestResult:
    """Ingest MCAP ``inputs`` (files or directories) into a dataset at ``out``.

    ``workers``: processes for scanning and decoding (0 = this process);
    ``on_error``: ``"fail"`` (first bad file fails the run, nothing written)
    or ``"skip"`` (bad files left out, with their reason in the report).
    """
    from dockrl.datasets.video import VideoConfig
    from dockrl.datasets.writer import DatasetWriter

    if on_error not in ON_ERROR:
        msg = f"on_error: expected one of {list(ON_ERROR)}, got {on_error!r}"
        raise PipelineError(msg)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        msg = f"workers: expected an integer >= 0, got {workers!r}"
        raise PipelineError(msg)
    tmap = topic_map if isinstance(topic_map, TopicMap) else load_topic_map(topic_map)
    out = Path(out)
    report_file = Path(report_path) if report_path is not None else default_report_path(out)
    paths = [str(p) for p in expand_inputs(inputs)]
    if video_codec not in CODEC_PRESETS:
        msg = f"video_codec: expected one of {sorted(CODEC_PRESETS)}, got {video_codec!r}"
        raise PipelineError(msg)
    video = VideoConfig(codec=video_codec, preset=CODEC_PRESETS[video_codec])

    scans = _scan_all(paths, tmap, workers, progress)
    shapes = _check_shapes(scans, tmap)
    for scan in scans:
        if not scan.ok and on_error == "fail":
            assert scan.error is not None
            raise scan.error
    good = [s for s in scans if s.ok]
    if not good:
        first = scans[0].error
        msg = f"{scans[0].path}: no input file could be ingested (first error: {first})"
        raise SourceError(msg)

    good_paths = [s.path for s in good]
    episodes_of: dict[str, list[int]] = {p: [] for p in paths}
    meta_episodes: dict[str, dict[str, Any]] = {}
    pool = _Workers(good_paths, tmap, shapes, workers) if workers >= 1 else None
    try:
        with DatasetWriter(
            out,
            fps=tmap.fps,
            features=_features(tmap, shapes, image_mode),
            robot_type=tmap.robot_type,
            video=video,
            use_videos=not image_mode,
            overwrite=overwrite,
        ) as writer:
            for i, path in enumerate(good_paths):
                events = (
                    pool.events(i) if pool is not None else iter_file_events(path, tmap, shapes)
                )
                for kind, payload in events:
                    if kind == "frame":
                        writer.add_frame(payload[0], payload[1])
                    else:
                        idx = writer.save_episode()
                        episodes_of[path].append(idx)
                        meta_episodes[str(idx)] = {
                            "source_file": path,
                            "file_episode": payload.episode,
                        }
                if progress is not None:
                    progress("write", i + 1, len(good_paths), path)
            files = [_file_report(s, episodes_of[s.path]) for s in scans]
            summary = _summary(files)
            if not tmap.action.vector:
                writer.set_metadata("actions", list(tmap.action.names))
            writer.set_metadata("episodes", meta_episodes)
            writer.set_metadata("ingest", {"topic_map": tmap.to_dict(), "report": summary})
            writer.finalize()
    finally:
        if pool is not None:
            pool.close()
    report = {"dataset": str(out), "topic_map": tmap.source, "summary": summary, "files": files}
    report_file.parent.mkdir(parents=True, exist_ok=True)
    report_file.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return IngestResult(out, report_file, report)
