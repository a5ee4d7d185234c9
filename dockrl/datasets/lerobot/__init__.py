"""The LeRobot v3.0 format: layout, info, writer, reader, statistics, video, sidecar, merge.

Front door: :class:`DatasetWriter` (atomic: a dataset is complete or
absent) and :class:`DatasetReader`; :class:`DatasetInfo` / :class:`Feature`
are ``meta/info.json``; :class:`Sidecar` is dockrl's ``meta/dockrl.json``
(lerobot ignores it); :func:`merge_datasets` joins datasets without
re-encoding video. Modules named ``_*`` are the writer's private parts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dockrl._exports import lazy_exports

if TYPE_CHECKING:
    from dockrl.datasets.lerobot.info import (
        CODEBASE_VERSION,
        INFO_PATH,
        SIDECAR_PATH,
        STATS_PATH,
        DatasetInfo,
        Feature,
        load_info,
        write_info,
    )
    from dockrl.datasets.lerobot.merge import MergeResult, check_compatible, merge_datasets
    from dockrl.datasets.lerobot.reader import DatasetReader, Episode, EpisodeInfo
    from dockrl.datasets.lerobot.reuse import PixelSource
    from dockrl.datasets.lerobot.sidecar import EpisodeProvenance, Sidecar
    from dockrl.datasets.lerobot.stats import dataset_stats, load_stats
    from dockrl.datasets.lerobot.video import VideoConfig
    from dockrl.datasets.lerobot.writer import DatasetWriter, write_dataset

#: Each exported name and the module that defines it (imported on first use,
#: so importing one module of the package does not import them all).
_EXPORTS = {
    "CODEBASE_VERSION": "dockrl.datasets.lerobot.info",
    "INFO_PATH": "dockrl.datasets.lerobot.info",
    "SIDECAR_PATH": "dockrl.datasets.lerobot.info",
    "STATS_PATH": "dockrl.datasets.lerobot.info",
    "DatasetInfo": "dockrl.datasets.lerobot.info",
    "Feature": "dockrl.datasets.lerobot.info",
    "load_info": "dockrl.datasets.lerobot.info",
    "write_info": "dockrl.datasets.lerobot.info",
    "DatasetWriter": "dockrl.datasets.lerobot.writer",
    "write_dataset": "dockrl.datasets.lerobot.writer",
    "DatasetReader": "dockrl.datasets.lerobot.reader",
    "Episode": "dockrl.datasets.lerobot.reader",
    "EpisodeInfo": "dockrl.datasets.lerobot.reader",
    "VideoConfig": "dockrl.datasets.lerobot.video",
    "dataset_stats": "dockrl.datasets.lerobot.stats",
    "load_stats": "dockrl.datasets.lerobot.stats",
    "EpisodeProvenance": "dockrl.datasets.lerobot.sidecar",
    "Sidecar": "dockrl.datasets.lerobot.sidecar",
    "PixelSource": "dockrl.datasets.lerobot.reuse",
    "MergeResult": "dockrl.datasets.lerobot.merge",
    "check_compatible": "dockrl.datasets.lerobot.merge",
    "merge_datasets": "dockrl.datasets.lerobot.merge",
}
__all__ = [
    "CODEBASE_VERSION",
    "INFO_PATH",
    "SIDECAR_PATH",
    "STATS_PATH",
    "DatasetInfo",
    "DatasetReader",
    "DatasetWriter",
    "Episode",
    "EpisodeInfo",
    "EpisodeProvenance",
    "Feature",
    "MergeResult",
    "PixelSource",
    "Sidecar",
    "VideoConfig",
    "check_compatible",
    "dataset_stats",
    "load_info",
    "load_stats",
    "merge_datasets",
    "write_dataset",
    "write_info",
]


__getattr__ = lazy_exports(__name__, _EXPORTS)
