"""The ingest stage: recordings (MCAP, ROS 1 / ROS 2 bags) → one LeRobot v3.0 dataset.

One streaming pass over the input files, in input order: each file is
opened (mapped topics checked), its messages joined into frames by the
as-of sync, the camera images decoded, and the frames streamed into one
:class:`~dockrl.datasets.lerobot.writer.DatasetWriter` episode by episode. With
``workers=1`` the reading and decoding run in a reader thread (a bounded queue)
while this process encodes the video, so decoding and encoding overlap; with
``workers >= 2`` the recordings are split into that many contiguous shards,
written in parallel by worker processes (or Ray tasks) and merged without
re-encoding (:mod:`dockrl.pipeline.stages.ingest_shards`). Episodes keep input
order, so the dataset is identical whatever ``workers``. ``workers=0`` runs all
in this process.

Errors: the writer is atomic, so with ``on_error="fail"`` the first bad file
fails the run and nothing appears at ``out``. With ``on_error="skip"`` a bad
file is left out and its reason goes to the report; if some of its frames
had already reached the writer, the write is restarted without it (only
then is work repeated).
"""

from __future__ import annotations

import functools
import queue as queue_mod
from collections import Counter
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.sidecar import EpisodeProvenance
from dockrl.datasets.recordings.limits import Limits
from dockrl.datasets.recordings.messages import decode_image
from dockrl.datasets.recordings.model import (
    Recording,
    SourceMessage,
    find_recordings,
    require_cdr,
    require_topics,
)
from dockrl.datasets.recordings.open import open_recording
from dockrl.datasets.recordings.plausible import ActionWatch, frame_warnings, map_warnings
from dockrl.datasets.recordings.ros2_schemas import (
    as_header_says,
    byte_order_hint,
    byte_order_warnings,
    check_distro,
)
from dockrl.datasets.recordings.sync import EpisodeEnd, SyncedFrame, SyncStats, sync_frames
from dockrl.datasets.recordings.topic_map import TopicMap, load_topic_map
from dockrl.errors import DockrlError, EncodingError, PipelineError, SourceError
from dockrl.io.jsonio import write_json
from dockrl.io.oserrors import reraise_as
from dockrl.io.outputs import refuse_existing, refuse_overlap
from dockrl.io.temporaries import remove_stale
from dockrl.pipeline.stages.ingest_shards import shards_name
from dockrl.pipeline.stages.ingest_video import CODECS_KEY, Remuxes, Tracks, frame_shapes
from dockrl.progress import Progress, Tally, emit, say

ON_ERROR = ("fail", "skip")
#: Encoder preset per codec (SVT-AV1 presets are numbers, x264's names).
CODEC_PRESETS: dict[str, int | str] = {
    "libsvtav1": 12,
    "libx264": "veryfast",
    "libx265": "ultrafast",
}
_QUEUE_EVENTS = 8

#: ("frame", (frame dict, task)) | ("end", EpisodeEnd) | ("stats", dict) | ("error", DockrlError)
Event = tuple[str, Any]


@dataclass(frozen=True)
class IngestResult:
    """Where ``ingest`` wrote the dataset and the report, and the report itself."""

    output: Path  # the dataset
    report_path: Path
    report: dict[str, Any]

    @property
    def summary(self) -> dict[str, Any]:
        """The report's ``summary`` (files, episodes, frames, dropped, ...)."""
        return dict(self.report.get("summary", {}))


def expand_inputs(inputs: Sequence[str | Path]) -> list[Path]:
    """Files as given, directories as their recordings (sorted, recursive; a bag dir is one)."""
    return find_recordings(inputs)


class _ImageCache:
    """Decode each camera message once (consecutive frames may share an image)."""

    def __init__(self, limits: Limits) -> None:
        self.last: dict[str, tuple[SourceMessage, NDArray[np.uint8]]] = {}
        self.limits = limits

    def get(self, name: str, msg: SourceMessage) -> NDArray[np.uint8]:
        hit = self.last.get(name)
        if hit is not None and hit[0] is msg:
            return hit[1]
        img = decode_image(msg, self.limits)
        self.last[name] = (msg, img)
        return img


def frame_dict(
    frame: SyncedFrame, tmap: TopicMap, images: _ImageCache, videos: Tracks | None = None
) -> dict[str, Any] | None:
    """The writer's frame of a synced frame (decodes the camera images; a compressed-video
    camera's value is its packet where passthrough applies); None when a camera's frame
    cannot be decoded (before the recording's first keyframe). State and action in the
    column layout of :mod:`dockrl.datasets.lerobot.layout`."""
    from dockrl.datasets.lerobot.layout import ingest_values

    out: dict[str, Any] = ingest_values(frame.state, frame.action, tmap)
    out["next.reward"] = np.array([frame.reward], dtype=np.float32)
    out["next.done"] = np.array([frame.done], dtype=np.bool_)
    if tmap.success is not None:
        out["next.success"] = np.array([frame.success], dtype=np.bool_)
    for cam in tmap.cameras:
        msg = frame.images[cam.name]
        if videos is not None and cam.name in videos.by_name:
            value = videos.value(cam.name, msg)
            if value is None:
                return None
            out[cam.key] = value
        else:
            out[cam.key] = images.get(cam.name, msg)
    if videos is not None and videos.by_name:
        out[CODECS_KEY] = videos.codecs()
    return out


def file_events(path: str, tmap: TopicMap, scratch: Path | None = None) -> Iterator[Event]:
    """The events of one file; its errors come as a last ``("error", err)`` event.

    ``scratch``: where a file-compressed rosbag2 storage file is decompressed (ingest
    passes the output's parent directory; the copy is removed when the file is done).

    The last ``("stats", ...)`` event is the file's report entry: the sync's
    counts plus ``decoded_with`` (topic -> its definition, for the topics not
    decoded with the recording's own, e.g. a ROS 2 typestore's) and
    ``cdr_big_endian`` (topic -> how it was decoded, for the topics whose CDR
    header says big-endian; one decoded big-endian, not listed in the map's
    ``cdr_little_endian``, also gets a warning, and an error naming it a hint).
    """
    stats = SyncStats()
    src: Recording | None = None
    try:
        with open_recording(
            path,
            ros_distro=tmap.ros_distro,
            typestore_types=tmap.typestore_types,
            cdr_little_endian=tmap.cdr_little_endian,
            limits=tmap.limits,
            scratch=scratch,
        ) as src:
            require_topics(src, tmap.topics(), nonempty=tmap.frame_topics())
            require_cdr(src, tmap.cdr_little_endian, tmap.source, "cdr_little_endian")
            if tmap.order == "log_time" and getattr(src, "stored_out_of_order", False):
                stats.warnings.append(
                    "stored out of log-time order: read sorted by log time (if each run "
                    'restarts the clock, set [episodes] split = "clock_reset")'
                )
            images = _ImageCache(tmap.limits)
            videos = Tracks(src, tmap)
            messages = videos.observe(src.iter_messages(tmap.topics(), order=tmap.order))
            actions = ActionWatch(tmap)  # implausible results: plausible.py
            frames = actions.watch(sync_frames(messages, tmap, path, stats))
            yield from _frame_events(frames, tmap, images, videos, stats)
            checks = [*getattr(src, "reader_warnings", []), *frame_warnings(src, tmap, stats)]
            checks += actions.found
            decoded_with = dict(sorted(src.decoded_with.items()))
            big_endian = dict(sorted(src.cdr_big_endian.items()))
    except DockrlError as err:
        yield "error", byte_order_hint(err, src.cdr_big_endian if src is not None else {})
        return
    stats.warnings.extend(byte_order_warnings(big_endian))
    stats.warnings.extend(videos.warnings())
    stats.warnings.extend(checks)
    yield (
        "stats",
        {
            **stats.to_dict(),
            "checks": checks,
            "decoded_with": decoded_with,
            "cdr_big_endian": big_endian,
            **({"video": videos.report()} if videos.by_topic else {}),
        },
    )


def _frame_events(
    events: Iterable[SyncedFrame | EpisodeEnd],
    tmap: TopicMap,
    images: _ImageCache,
    videos: Tracks,
    stats: SyncStats,
) -> Iterator[Event]:
    """The sync's frames as writer frames; a frame whose camera cannot be decoded is
    dropped (``undecodable:<topic>``), an episode left without frames skipped."""
    kept = 0
    for event in events:
        if isinstance(event, EpisodeEnd):
            videos.start = True
            if kept:
                yield "end", event
            else:
                stats.episodes -= 1
                stats.empty_episodes += 1
            kept = 0
            continue
        frame = frame_dict(event, tmap, images, videos)
        if frame is None:
            stats.frames -= 1
            lost = [c.topic for c in tmap.cameras if c.name in videos.by_name]
            stats.dropped[f"undecodable:{lost[0]}"] += 1
            continue
        videos.start = False
        kept += 1
        yield "frame", (frame, event.task)


class _Thread:
    """One producer thread in this process (no pickling; the decoders release the GIL)."""

    def __init__(self, paths: list[str], tmap: TopicMap, scratch: Path | None) -> None:
        import threading

        self.queue: queue_mod.Queue[Event] = queue_mod.Queue(maxsize=_QUEUE_EVENTS)
        self.stop = threading.Event()
        self.thread = threading.Thread(
            target=self._run,
            args=(paths, tmap, scratch),
            daemon=True,
            name="dockrl-ingest-reader",
        )
        self.thread.start()

    def _run(self, paths: list[str], tmap: TopicMap, scratch: Path | None) -> None:
        for path in paths:
            try:
                for event in file_events(path, tmap, scratch):
                    if not self._put(event):
                        return
            except Exception as err:  # a bug must still reach the consumer as one line
                self._put(("error", PipelineError(f"{path}: ingest reader failed: {err!r}")))
            if not self._put(("done", None)):
                return

    def _put(self, event: Event) -> bool:
        while not self.stop.is_set():
            try:
                self.queue.put(event, timeout=0.1)
                return True
            except queue_mod.Full:
                continue
        return False

    def events(self, position: int) -> Iterator[Event]:
        while True:
            try:
                kind, payload = self.queue.get(timeout=1.0)
            except queue_mod.Empty:
                if not self.thread.is_alive():
                    msg = "ingest reader thread stopped without finishing its files"
                    raise PipelineError(msg) from None
                continue
            if kind == "done":
                return
            yield kind, payload

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)


#: A ``("ingest", "frames")`` event (total unknown) every this many frames written, so
#: a long recording shows progress before its file is done.
FRAMES_PER_EVENT = 100


class _Restart(Exception):
    """Internal: a skipped file had frames in the writer; write again without it."""


@dataclass
class _Options:
    tmap: TopicMap
    out: Path
    workers: int
    skip: bool
    video: Any
    image_mode: bool
    overwrite: bool
    progress: Progress | None
    executor: str = "local"
    address: str | None = None
    encoder_threads: int | None = None
    #: (recording, camera key -> image shape) every frame must have (shards: the first's)
    shapes: tuple[str, dict[str, tuple[int, ...]]] | None = None
    #: the sidecar's ``task`` record (docs/tasks.md), None when the task is unknown
    task: dict[str, Any] | None = None


def _features(
    tmap: TopicMap, shapes: dict[str, tuple[int, ...]], image_mode: bool
) -> dict[str, Any]:
    from dockrl.datasets.lerobot.info import Feature
    from dockrl.datasets.lerobot.layout import ingest_features

    feats: dict[str, Feature] = ingest_features(tmap)
    feats["next.reward"] = Feature("float32", (1,))
    feats["next.done"] = Feature("bool", (1,))
    if tmap.success is not None:
        feats["next.success"] = Feature("bool", (1,))
    for cam in tmap.cameras:
        shape = tuple(int(s) for s in shapes[cam.key])
        feats[cam.key] = Feature(
            "image" if image_mode else "video", shape, ["height", "width", "channels"]
        )
    return feats


class _Attempt:
    """One write of the active files into a fresh writer."""

    def __init__(self, opt: _Options, paths: list[str], errors: dict[str, DockrlError]) -> None:
        self.opt = opt
        self.paths = paths
        self.errors = errors
        self.writer: Any = None
        self.shapes_from = ""
        self.stats: dict[str, dict[str, Any]] = {}
        self.episodes: dict[str, list[int]] = {p: [] for p in paths}
        self.meta_episodes: dict[int, EpisodeProvenance] = {}
        self.frames = 0  # written so far, for progress inside long recordings
        self.episode_frames = 0
        self.remuxes = Remuxes(opt.tmap, opt.out)

    def _open_writer(self, shapes: dict[str, tuple[int, ...]], path: str) -> None:
        from dockrl.datasets.lerobot.writer import DatasetWriter

        opt = self.opt
        self.shapes_from = self.shapes_from or path
        self.writer = DatasetWriter(
            opt.out,
            fps=opt.tmap.fps,
            features=_features(opt.tmap, shapes, opt.image_mode),
            robot_type=opt.tmap.robot_type,
            video=opt.video,
            camera_video=self.remuxes.camera_video(opt.video, CODEC_PRESETS),
            use_videos=not opt.image_mode,
            overwrite=opt.overwrite,
        )

    def _check_images(self, got_shapes: dict[str, tuple[int, ...]], path: str) -> None:
        """Image sizes as in the first recording (``opt.shapes`` for a shard)."""
        if self.opt.shapes is not None:
            self.shapes_from, shapes = self.opt.shapes
        elif self.writer is not None:
            shapes = {k: f.shape for k, f in self.writer.features.items()}
        else:
            return
        for cam in self.opt.tmap.cameras:
            want = shapes[cam.key]
            got = got_shapes[cam.key]
            if tuple(got) != tuple(want):
                msg = (
                    f"{path}: topic {cam.topic}: image size {list(got)} differs from "
                    f"{list(want)} in {self.shapes_from}"
                )
                raise EncodingError(msg)

    def _fail(self, path: str, err: DockrlError, touched: bool) -> None:
        if not self.opt.skip:
            raise err
        self.errors[path] = err
        if touched:
            raise _Restart

    def _file(self, path: str, events: Iterator[Event]) -> None:
        touched = failed = False
        for kind, payload in events:
            if failed:
                continue  # drain the rest of a skipped file's events
            if kind == "error":
                self._fail(path, payload, touched)
                failed = True
            elif kind == "stats":
                self.stats[path] = payload
            elif kind == "end":
                idx = self.writer.save_episode(self.remuxes.episode_videos(self.episode_frames))
                self.episode_frames = 0
                self.episodes[path].append(idx)
                self.meta_episodes[idx] = EpisodeProvenance(
                    source_file=path, file_episode=payload.episode
                )
            else:
                frame, task = payload
                try:
                    frame = self.remuxes.take(frame, self.writer, path)
                    self._check_images(self.remuxes.shapes(payload[0]), path)
                except EncodingError as err:
                    self._fail(path, err, touched)
                    failed = True
                    continue
                if self.writer is None:
                    self._open_writer(self.remuxes.shapes(payload[0]), path)
                elif not touched:  # one video file per recording (see start_new_video_files)
                    self.writer.start_new_video_files()
                self.writer.add_frame(frame, task)
                touched = True
                self.frames += 1
                self.episode_frames += 1
                if self.frames % FRAMES_PER_EVENT == 0:
                    emit(
                        self.opt.progress,
                        "ingest",
                        unit="frames",
                        done=self.frames,
                        message=Path(path).name,
                    )

    def run(self) -> None:
        opt = self.opt
        scratch = opt.out.parent  # file-compressed bags are decompressed beside the output
        pool = _Thread(self.paths, opt.tmap, scratch) if opt.workers >= 1 else None
        files = Tally(opt.progress, "ingest", "files", total=len(self.paths))
        try:
            for pos, path in enumerate(self.paths):
                events = (
                    pool.events(pos) if pool is not None else file_events(path, opt.tmap, scratch)
                )
                self._file(path, events)
                files.advance(message=Path(path).name, item=path)
        except BaseException:
            if self.writer is not None:
                self.writer.abort()
            raise
        finally:
            if pool is not None:
                pool.close()
            self.remuxes.close()


def _file_report(path: str, attempt: _Attempt, errors: dict[str, DockrlError]) -> dict[str, Any]:
    entry: dict[str, Any] = {"path": path, "status": "skipped" if path in errors else "ok"}
    if path in errors:
        entry.update(
            episodes=0,
            frames=0,
            dropped={},
            sync_age_s={},
            warnings=[],
            checks=[],
            decoded_with={},
            cdr_big_endian={},
        )
        entry["error"] = str(errors[path])
    else:
        entry.update(attempt.stats[path])
    entry["episode_indices"] = attempt.episodes.get(path, [])
    return entry


def big_endian_as_is(report: dict[str, Any]) -> list[str]:
    """The topics of a report decoded big-endian because their CDR header says so (not
    listed in ``cdr_little_endian``), sorted."""
    return sorted({t for f in report["files"] for t in as_header_says(f["cdr_big_endian"])})


def _summary(files: list[dict[str, Any]]) -> dict[str, Any]:
    dropped: Counter[str] = Counter()
    for f in files:
        dropped.update(f.get("dropped", {}))
    return {
        "files": len(files),
        "files_ok": sum(f["status"] == "ok" for f in files),
        "files_skipped": sum(f["status"] != "ok" for f in files),
        "episodes": sum(f["episodes"] for f in files),
        "empty_episodes": sum(f.get("empty_episodes", 0) for f in files),
        "frames": sum(f["frames"] for f in files),
        "dropped": dict(sorted(dropped.items())),
    }


def default_report_path(out: Path) -> Path:
    """``DIR.ingest-report.json`` beside the dataset directory.

    >>> default_report_path(Path("data/demos")).as_posix()
    'data/demos.ingest-report.json'
    """
    return out.parent / f"{out.name}.ingest-report.json"


def first_shapes(paths: list[str], tmap: TopicMap) -> tuple[str, dict[str, tuple[int, ...]]] | None:
    """The camera image shapes of the first frame of the first readable recording."""
    if not tmap.cameras:
        return None
    for path in paths:
        events = file_events(path, tmap)
        try:
            for kind, payload in events:
                if kind == "frame":
                    return path, frame_shapes(payload[0], tmap, path)
        finally:
            events.close()  # type: ignore[attr-defined]
    return None


def ingest_sidecar(
    tmap: TopicMap,
    episodes: dict[int, Any],
    summary: dict[str, Any],
    task: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``meta/dockrl.json`` of an ingested dataset (as JSON keys, in order)."""
    from dockrl.datasets.lerobot.layout import ingest_sidecar_fields
    from dockrl.datasets.lerobot.sidecar import Sidecar

    sidecar = Sidecar(
        **ingest_sidecar_fields(tmap),
        topic_map=tmap.to_dict(),
        task=task,
        episodes=episodes,
        runs={"ingest": summary},
    )
    return sidecar.to_dict()


def write_here(paths: list[str], opt: _Options) -> tuple[list[dict[str, Any]], bool]:
    """Write ``paths`` into ``opt.out`` in this process: the files' report entries and
    whether a dataset was written (False when every file was skipped)."""
    errors: dict[str, DockrlError] = {}
    while True:
        attempt = _Attempt(opt, [p for p in paths if p not in errors], errors)
        try:
            attempt.run()
            break
        except _Restart:  # a skipped file had frames written: start over without it
            say(opt.progress, "ingest", f"{list(errors)[-1]}: skipped; writing the others again")
            continue
    files = [_file_report(p, attempt, errors) for p in paths]
    writer = attempt.writer
    if writer is None:
        return files, False
    tmap = opt.tmap
    try:
        side = ingest_sidecar(tmap, attempt.meta_episodes, _summary(files), opt.task)
        for key, value in side.items():
            writer.set_metadata(key, value)
        writer.finalize()
    except BaseException:
        writer.abort()
        raise
    return files, True


def _check_args(on_error: str, workers: int, video_codec: str) -> None:
    if on_error not in ON_ERROR:
        msg = f"on_error: expected one of {list(ON_ERROR)}, got {on_error!r}"
        raise PipelineError(msg)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        msg = f"workers: expected an integer >= 0, got {workers!r}"
        raise PipelineError(msg)
    if video_codec not in CODEC_PRESETS:
        msg = f"video_codec: expected one of {sorted(CODEC_PRESETS)}, got {video_codec!r}"
        raise PipelineError(msg)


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
    executor: str = "local",
    address: str | None = None,
    ros_distro: str | None = None,
    encoder_threads: int | None = None,
    task: str | Path | None = None,
    environment_state: bool | None = None,
) -> IngestResult:
    """Ingest recordings ``inputs`` (files, bag directories or directories of them) into
    a dataset at ``out``.

    ``workers``: 0 = everything in this process, 1 = recordings decoded in
    a reader thread while this process encodes, ``N >= 2`` = N shards
    (contiguous groups of recordings) written in parallel by local worker
    processes (``executor="ray"``: Ray tasks, on the cluster at ``address``
    or a local instance) and merged without re-encoding — the dataset's
    content is the same whatever ``workers`` (every recording's episodes
    start a new video file); ``encoder_threads``: threads per video encoder
    (default: the codec's own for one writer, cores / N for N shards);
    ``ros_distro``: the ROS 2 typestore for topics the recordings do not
    define (bags without definitions whose metadata names no distribution,
    empty MCAP schemas; default: the topic map's ``ros_distro``, else
    humble); ``environment_state``: write ``observation.environment_state`` (the
    state) when there is no camera (default: the topic map's ``environment_state``);
    ``on_error``:
    ``"fail"`` (the first bad file fails the run, nothing is written) or
    ``"skip"`` (bad files left out, with their reason in the report);
    ``task``: the task the recordings were made in (a task file or a task id,
    kept in the sidecar's ``task``; default: the ``task`` of a
    ``teleop_report.json`` in an input directory, as ``teleop-sim`` writes).
    Returns the dataset path, the report path and the report.
    """
    from dockrl.datasets.lerobot.video import VideoConfig

    _check_args(on_error, workers, video_codec)
    tmap = topic_map if isinstance(topic_map, TopicMap) else load_topic_map(topic_map)
    if ros_distro is not None:  # --ros-distro: the typestore when a bag names none
        check_distro(ros_distro)
        tmap = replace(tmap, ros_distro=ros_distro)
    if environment_state is not None:
        tmap = replace(tmap, environment_state=environment_state)
    out = Path(out)
    report_file = Path(report_path) if report_path is not None else default_report_path(out)
    paths = [str(p) for p in expand_inputs(inputs)]
    given = [*paths, *([topic_map] if isinstance(topic_map, str | Path) else [])]
    from dockrl.pipeline.stages.teleop_task import recordings_task

    task_record = recordings_task(inputs, task)
    refuse_existing(out, overwrite, inputs=given)
    refuse_overlap(report_file, given)
    remove_stale(out.parent, shards_name(out))  # shards of a killed sharded ingest
    opt = _Options(
        tmap=tmap,
        out=out,
        workers=workers,
        skip=on_error == "skip",
        video=VideoConfig(
            codec=video_codec, preset=CODEC_PRESETS[video_codec], threads=encoder_threads
        ),
        image_mode=image_mode,
        overwrite=overwrite,
        progress=progress,
        executor=executor,
        address=address,
        encoder_threads=encoder_threads,
        task=task_record,
    )
    if executor not in ("local", "ray"):
        msg = f"executor: unknown executor {executor!r} (choose from local, ray)"
        raise PipelineError(msg)
    if executor == "local" and workers <= 1:
        files, wrote = write_here(paths, opt)
    else:  # shards written in parallel, then merged (see ingest_shards)
        from dockrl.pipeline.stages.ingest_shards import write_sharded

        files, wrote = write_sharded(
            paths,
            opt,
            write=write_here,
            shapes=first_shapes,
            sidecar=functools.partial(ingest_sidecar, task=task_record),
            summary=_summary,
        )
    if not wrote:
        first = next((f["error"] for f in files if f.get("error")), "?")
        msg = f"{paths[0]}: no input file could be ingested (first error: {first})"
        raise SourceError(msg)
    summary = _summary(files)
    report = {"dataset": str(out), "topic_map": tmap.source, "summary": summary, "files": files}
    report["warnings"] = map_warnings(tmap)
    with reraise_as(PipelineError, report_file):  # complete or absent; the dataset stays
        write_json(report_file, report)
    return IngestResult(out, report_file, report)
