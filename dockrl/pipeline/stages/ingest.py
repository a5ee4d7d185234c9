"""The ingest stage: recordings (MCAP, ROS 1 / ROS 2 bags) → one LeRobot v3.0 dataset.

One streaming pass over the input files, in input order: each file is
opened (mapped topics checked), its messages joined into frames by the
as-of sync, the camera images decoded (the reading side,
:mod:`dockrl.pipeline.stages.ingest_read`), and the frames streamed into one
:class:`~dockrl.datasets.lerobot.writer.DatasetWriter` episode by episode (the
writing side, :mod:`dockrl.pipeline.stages.ingest_write`). With
``workers=1`` the reading and decoding run in a reader thread (a bounded queue)
while this process encodes the video, so decoding and encoding overlap; with
``workers >= 2`` the recordings are split into that many contiguous shards,
written in parallel by worker processes (or Ray tasks) and merged without
re-encoding (:mod:`dockrl.pipeline.stages.ingest_shards`). Episodes keep input
order, so the dataset is identical whatever ``workers``. ``workers=0`` runs all
in this process. The report beside the dataset:
:mod:`dockrl.pipeline.stages.ingest_report`.

Errors: the writer is atomic, so with ``on_error="fail"`` the first bad file
fails the run and nothing appears at ``out``. With ``on_error="skip"`` a bad
file is left out and its reason goes to the report; if some of its frames
had already reached the writer, the write is restarted without it (only
then is work repeated).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from dockrl.datasets.recordings.model import find_recordings
from dockrl.datasets.recordings.plausible import map_warnings
from dockrl.datasets.recordings.ros2_schemas import check_distro
from dockrl.datasets.recordings.topic_map import TopicMap, load_topic_map
from dockrl.errors import PipelineError, SourceError
from dockrl.executors import EXECUTORS
from dockrl.io.jsonio import write_json
from dockrl.io.oserrors import reraise_as
from dockrl.io.outputs import refuse_existing, refuse_overlap
from dockrl.io.temporaries import remove_stale
from dockrl.pipeline.stages.ingest_report import default_report_path, summarize
from dockrl.pipeline.stages.ingest_shards import shards_name
from dockrl.pipeline.stages.ingest_write import CODEC_PRESETS, WriteJob, write_here
from dockrl.progress import Progress

ON_ERROR = ("fail", "skip")


@dataclass(frozen=True)
class IngestOptions:
    """How :func:`ingest` writes, checked once when built (one-line errors naming the field).

    ``workers``: 0 = everything in this process, 1 = recordings decoded in
    a reader thread while this process encodes, ``N >= 2`` = N shards
    (contiguous groups of recordings) written in parallel by local worker
    processes (``executor="ray"``: Ray tasks, on the cluster at ``address``
    or a local instance) and merged without re-encoding — the dataset's
    content is the same whatever ``workers`` (every recording's episodes
    start a new video file); ``on_error``: ``"fail"`` (the first bad file
    fails the run, nothing is written) or ``"skip"`` (bad files left out,
    with their reason in the report); ``report_path``: the report JSON
    (default: ``DIR.ingest-report.json`` beside the dataset);
    ``video_codec``: one of :data:`~dockrl.pipeline.stages.ingest_write.CODEC_PRESETS`;
    ``image_mode``: images as PNG in the parquet, not video; ``overwrite``:
    replace an existing dataset; ``ros_distro``: the ROS 2 typestore for
    topics the recordings do not define (bags without definitions whose
    metadata names no distribution, empty MCAP schemas; default: the topic
    map's ``ros_distro``, else humble); ``encoder_threads`` (>= 1): threads
    per video encoder (default: the codec's own for one writer, cores / N for
    N shards); ``task``: the task the recordings were made in (a task file or
    a task id, kept in the sidecar's ``task``; default: the ``task`` of a
    ``teleop_report.json`` in an input directory, as ``teleop-sim`` writes);
    ``environment_state``: write ``observation.environment_state`` (the state)
    when there is no camera (default: the topic map's ``environment_state``).

    >>> IngestOptions(workers=-1)
    Traceback (most recent call last):
    ...
    dockrl.errors.PipelineError: workers: expected an integer >= 0, got -1
    """

    workers: int = 1
    on_error: str = "fail"
    report_path: str | Path | None = None
    video_codec: str = "libsvtav1"
    image_mode: bool = False
    overwrite: bool = False
    executor: str = "local"
    address: str | None = None
    ros_distro: str | None = None
    encoder_threads: int | None = None
    task: str | Path | None = None
    environment_state: bool | None = None

    def __post_init__(self) -> None:
        if self.on_error not in ON_ERROR:
            msg = f"on_error: expected one of {list(ON_ERROR)}, got {self.on_error!r}"
            raise PipelineError(msg)
        for name, least, value in (
            ("workers", 0, self.workers),
            ("encoder_threads", 1, 1 if self.encoder_threads is None else self.encoder_threads),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                msg = f"{name}: expected an integer >= {least}, got {value!r}"
                raise PipelineError(msg)
        if self.video_codec not in CODEC_PRESETS:
            msg = f"video_codec: expected one of {sorted(CODEC_PRESETS)}, got {self.video_codec!r}"
            raise PipelineError(msg)
        if self.executor not in EXECUTORS:
            known = ", ".join(sorted(EXECUTORS))
            msg = f"executor: unknown executor {self.executor!r} (choose from {known})"
            raise PipelineError(msg)
        if self.ros_distro is not None:  # the typestore when a bag names none
            check_distro(self.ros_distro)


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


def ingest(
    inputs: Sequence[str | Path],
    topic_map: TopicMap | str | Path,
    out: str | Path,
    options: IngestOptions | None = None,
    *,
    progress: Progress | None = None,
) -> IngestResult:
    """Ingest recordings ``inputs`` (files, bag directories or directories of them) into
    a dataset at ``out``, as ``options`` say (:class:`IngestOptions`; None: the defaults).

    Before any work: an existing ``out`` is refused unless ``options.overwrite``,
    an output that would replace an input always (``io/outputs.py``). Returns the
    dataset path, the report path and the report.
    """
    opt = options if options is not None else IngestOptions()
    tmap = _topic_map(topic_map, opt)
    out = Path(out)
    report_file = Path(opt.report_path) if opt.report_path is not None else default_report_path(out)
    paths = [str(p) for p in expand_inputs(inputs)]
    given = [*paths, *([topic_map] if isinstance(topic_map, str | Path) else [])]
    from dockrl.pipeline.stages.teleop_task import recordings_task

    task_record = recordings_task(inputs, opt.task)
    refuse_existing(out, opt.overwrite, inputs=given)
    refuse_overlap(report_file, given)
    remove_stale(out.parent, shards_name(out))  # shards of a killed sharded ingest
    job = _write_job(tmap, out, opt, progress, task_record)
    files, wrote = _write(paths, job)
    if not wrote:
        first = next((f["error"] for f in files if f.get("error")), "?")
        msg = f"{paths[0]}: no input file could be ingested (first error: {first})"
        raise SourceError(msg)
    report = {
        "dataset": str(out),
        "topic_map": tmap.source,
        "summary": summarize(files),
        "files": files,
        "warnings": map_warnings(tmap),
    }
    with reraise_as(PipelineError, report_file):  # complete or absent; the dataset stays
        write_json(report_file, report)
    return IngestResult(out, report_file, report)


def _topic_map(topic_map: TopicMap | str | Path, opt: IngestOptions) -> TopicMap:
    """The topic map, with the options that override its own keys."""
    tmap = topic_map if isinstance(topic_map, TopicMap) else load_topic_map(topic_map)
    if opt.ros_distro is not None:
        tmap = replace(tmap, ros_distro=opt.ros_distro)
    if opt.environment_state is not None:
        tmap = replace(tmap, environment_state=opt.environment_state)
    return tmap


def _write_job(
    tmap: TopicMap,
    out: Path,
    opt: IngestOptions,
    progress: Progress | None,
    task: dict[str, Any] | None,
) -> WriteJob:
    from dockrl.datasets.lerobot.video import VideoConfig

    video = VideoConfig(
        codec=opt.video_codec, preset=CODEC_PRESETS[opt.video_codec], threads=opt.encoder_threads
    )
    return WriteJob(
        tmap=tmap,
        out=out,
        workers=opt.workers,
        skip=opt.on_error == "skip",
        video=video,
        image_mode=opt.image_mode,
        overwrite=opt.overwrite,
        progress=progress,
        executor=opt.executor,
        address=opt.address,
        encoder_threads=opt.encoder_threads,
        task=task,
    )


def _write(paths: list[str], job: WriteJob) -> tuple[list[dict[str, Any]], bool]:
    """In this process (``workers`` <= 1, local), else as shards written in parallel
    and merged (:mod:`dockrl.pipeline.stages.ingest_shards`)."""
    if job.executor == "local" and job.workers <= 1:
        return write_here(paths, job)
    from dockrl.pipeline.stages.ingest_shards import write_sharded

    return write_sharded(paths, job)
