"""Sharded parallel ingest: N workers each write a complete dataset, then one merge.

The recordings are split into N contiguous groups of about equal bytes
(:func:`shard_paths`); worker *k* ingests group *k* into its own shard (its
own data and video files, statistics and encoder, with
:func:`~dockrl.pipeline.stages.ingest_write.write_here` — the same code as a
single writer) under a hidden directory beside the output, on the local
process pool or as Ray tasks (:mod:`dockrl.executors`). Then
:func:`dockrl.datasets.lerobot.merge.merge_datasets` assembles the shards in order:
episodes keep input order, video files are adopted (hard links on the same
file system) and renumbered, nothing is re-encoded, statistics are merged
exactly and tasks re-indexed. Since every recording's episodes start a new
video file in any case, the dataset's content (every frame, every
statistic) does not depend on N.

Ray tasks write to the output's file system, so on a remote cluster the
output directory must be shared with the workers.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

from dockrl.io.temporaries import make_temp_dir
from dockrl.pipeline.stages.ingest_read import first_shapes
from dockrl.pipeline.stages.ingest_report import summarize
from dockrl.pipeline.stages.ingest_write import WriteJob, ingest_sidecar, write_here


def shard_paths(paths: list[str], n: int) -> list[list[str]]:
    """``n`` contiguous groups of ``paths`` (input order kept) of about equal total bytes.

    >>> shard_paths(["a", "b", "c"], 5)  # missing files count as 1 byte
    [['a'], ['b'], ['c']]
    """
    sizes = [max(1, Path(p).stat().st_size if Path(p).is_file() else _dir_size(p)) for p in paths]
    n = max(1, min(n, len(paths)))
    total = sum(sizes)
    groups: list[list[str]] = [[] for _ in range(n)]
    done, k = 0, 0
    for i, (path, size) in enumerate(zip(paths, sizes, strict=True)):
        left = len(paths) - i  # every later group needs at least one file
        past_target = done + size / 2 > total * (k + 1) / n  # the file's middle is beyond
        if groups[k] and k < n - 1 and (past_target or left <= n - 1 - k):
            k += 1
        groups[k].append(path)
        done += size
    return groups


def _dir_size(path: str) -> int:
    p = Path(path)
    if not p.exists():
        return 1
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file())


def default_encoder_threads(workers: int) -> int:
    """Encoder threads per shard so that N workers share the machine's cores."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def shards_name(out: Path) -> str:
    """The shards' temporary beside ``out`` is ``.<this>.tmp-XXXXXXXX``."""
    return f"{out.name}.shards"


def write_shard(job: tuple[list[str], WriteJob]) -> tuple[list[dict[str, Any]], bool]:
    """Worker body: one shard, written like a single ingest (reader thread + writer)."""
    paths, opt = job
    return write_here(paths, opt)


ShardResult = tuple[list[dict[str, Any]], bool]


def _run_shards(
    jobs: list[tuple[list[str], WriteJob]], groups: list[list[str]], n_files: int, opt: WriteJob
) -> list[ShardResult]:
    """Every shard written on the executor, their files counted as shards finish."""
    from dockrl.executors import make_executor
    from dockrl.progress import Tally

    with make_executor(opt.executor, workers=len(jobs), address=opt.address) as ex:
        files_done = Tally(opt.progress, "ingest", "files", total=n_files)

        def done(i: int, result: ShardResult) -> None:
            # shards finish in any order: count their files as they come
            files_done.advance(len(groups[i]), message=f"shard {i + 1} of {len(groups)}")

        return ex.map(write_shard, jobs, on_result=done)


def _renumbered(
    jobs: list[tuple[list[str], WriteJob]], results: list[ShardResult]
) -> tuple[list[dict[str, Any]], list[Path]]:
    """The files' report entries with merged episode indices, and the shards written."""
    files: list[dict[str, Any]] = []
    shards: list[Path] = []
    offset = 0
    for (_, job_opt), (entries, wrote) in zip(jobs, results, strict=True):
        for entry in entries:
            entry["episode_indices"] = [offset + i for i in entry["episode_indices"]]
        files.extend(entries)
        if wrote:
            shards.append(job_opt.out)
            offset += sum(e["episodes"] for e in entries)
    return files, shards


def _merge_shards(shards: list[Path], files: list[dict[str, Any]], opt: WriteJob) -> None:
    """Merge the shards into ``opt.out`` with the sidecar one writer would have written
    (provenance as recorded, renumbered)."""
    from dockrl.datasets.lerobot.merge import merge_datasets
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.datasets.lerobot.sidecar import Sidecar
    from dockrl.progress import say

    episodes: dict[int, Any] = {}
    for shard in shards:
        side = DatasetReader(shard).sidecar
        for j in range(len(side.episodes)):
            episodes[len(episodes)] = side.provenance(j)
    merged = Sidecar.from_dict(ingest_sidecar(opt.tmap, episodes, summarize(files), opt.task))
    say(opt.progress, "ingest", f"merging {len(shards)} shards into {opt.out}")
    merge_datasets(shards, opt.out, overwrite=opt.overwrite, sidecar=merged, progress=opt.progress)


def write_sharded(paths: list[str], opt: WriteJob) -> tuple[list[dict[str, Any]], bool]:
    """Write ``paths`` as shards in parallel and merge them into ``opt.out``.

    Returns the files' report entries (episode indices of the merged dataset)
    and whether anything was written.
    """
    groups = shard_paths(paths, max(1, opt.workers))
    threads = opt.encoder_threads or default_encoder_threads(len(groups))
    video = replace(opt.video, threads=threads)
    first = first_shapes(paths, opt.tmap)  # every shard checks images against the first
    # owned by this process: the next ingest of opt.out removes it if we are killed
    tmp = make_temp_dir(opt.out.parent, shards_name(opt.out))
    try:
        jobs = [
            (
                group,
                replace(
                    opt,
                    out=tmp / f"shard-{k:03d}",
                    workers=1,
                    video=video,
                    progress=None,
                    shapes=first,
                ),
            )
            for k, group in enumerate(groups)
        ]
        results = _run_shards(jobs, groups, len(paths), opt)
        files, shards = _renumbered(jobs, results)
        if not shards:
            return files, False
        _merge_shards(shards, files, opt)
        return files, True
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
