"""Ingest, the writing side: recordings -> one dataset, in this process.

:func:`write_here` writes a list of recordings into one
:class:`~dockrl.datasets.lerobot.writer.DatasetWriter` (the single-writer
ingest, and each shard of :mod:`dockrl.pipeline.stages.ingest_shards`): an
:class:`_Attempt` takes every file's events (:mod:`dockrl.pipeline.stages.ingest_read`;
a reader thread when ``job.workers >= 1``), opens the writer on the first frame
(features from the topic map and the first images), checks later images against
those sizes, saves each episode with its provenance and finalizes with the
sidecar (:func:`ingest_sidecar`). With ``job.skip`` a bad file is left out; if
it had frames in the writer already, the write starts over without it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dockrl.datasets.lerobot.sidecar import EpisodeProvenance
from dockrl.datasets.recordings.topic_map import TopicMap
from dockrl.errors import DockrlError, EncodingError
from dockrl.pipeline.stages.ingest_read import Event, ReaderThread, file_events
from dockrl.pipeline.stages.ingest_report import file_entry, summarize
from dockrl.pipeline.stages.ingest_video import Remuxes
from dockrl.progress import Progress, Tally, emit, say

#: Encoder preset per codec (SVT-AV1 presets are numbers, x264's names).
CODEC_PRESETS: dict[str, int | str] = {
    "libsvtav1": 12,
    "libx264": "veryfast",
    "libx265": "ultrafast",
}
#: A ``("ingest", "frames")`` event (total unknown) every this many frames written, so
#: a long recording shows progress before its file is done.
FRAMES_PER_EVENT = 100


class _Restart(Exception):
    """Internal: a skipped file had frames in the writer; write again without it."""


@dataclass
class WriteJob:
    """What one writer needs: the resolved topic map, the output and how to write it
    (built by :func:`dockrl.pipeline.stages.ingest.ingest`; a shard gets a copy with its
    own ``out``, ``workers=1`` and the first recording's image ``shapes``)."""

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

    def __init__(self, opt: WriteJob, paths: list[str], errors: dict[str, DockrlError]) -> None:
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
        pool = ReaderThread(self.paths, opt.tmap, scratch) if opt.workers >= 1 else None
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


def write_here(paths: list[str], opt: WriteJob) -> tuple[list[dict[str, Any]], bool]:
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
    files = [
        file_entry(p, attempt.stats.get(p, {}), attempt.episodes.get(p, []), errors.get(p))
        for p in paths
    ]
    writer = attempt.writer
    if writer is None:
        return files, False
    tmap = opt.tmap
    try:
        side = ingest_sidecar(tmap, attempt.meta_episodes, summarize(files), opt.task)
        for key, value in side.items():
            writer.set_metadata(key, value)
        writer.finalize()
    except BaseException:
        writer.abort()
        raise
    return files, True
