"""Ingest, the reading side: one recording -> the writer's frames, as events.

:func:`file_events` opens a recording (mapped topics checked), joins its
messages into frames with the as-of sync
(:func:`~dockrl.datasets.recordings.sync.sync_frames`), decodes the camera
images (:class:`ImageCache`, once per message; a compressed-video camera's
packets where passthrough applies, :mod:`dockrl.pipeline.stages.ingest_video`)
and yields ``("frame", (frame dict, task))``, ``("end", EpisodeEnd)``, one
last ``("stats", report entry)``, or an ``("error", DockrlError)`` that ends the
file. :class:`ReaderThread` runs that for a list of files in one thread of this
process behind a bounded queue (ingest's ``workers=1``); the writing side is
:mod:`dockrl.pipeline.stages.ingest_write`.
"""

from __future__ import annotations

import queue as queue_mod
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.recordings.limits import Limits
from dockrl.datasets.recordings.messages import decode_image
from dockrl.datasets.recordings.model import Recording, SourceMessage, require_cdr, require_topics
from dockrl.datasets.recordings.open import open_recording
from dockrl.datasets.recordings.plausible import ActionWatch, frame_warnings
from dockrl.datasets.recordings.ros2_schemas import byte_order_hint, byte_order_warnings
from dockrl.datasets.recordings.sync import EpisodeEnd, SyncedFrame, SyncStats, sync_frames
from dockrl.datasets.recordings.topic_map import TopicMap
from dockrl.errors import DockrlError, PipelineError
from dockrl.pipeline.stages.ingest_video import CODECS_KEY, Tracks, frame_shapes

#: ("frame", (frame dict, task)) | ("end", EpisodeEnd) | ("stats", dict) | ("error", DockrlError)
Event = tuple[str, Any]
#: Events the reader thread may queue ahead of the writer.
_QUEUE_EVENTS = 8


class ImageCache:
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
    frame: SyncedFrame, tmap: TopicMap, images: ImageCache, videos: Tracks | None = None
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
            images = ImageCache(tmap.limits)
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
    images: ImageCache,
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


class ReaderThread:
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
