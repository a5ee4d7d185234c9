"""An episode's pixels in a derived dataset: reused as encoded, or streamed when they change.

Stages that derive a dataset from another (discretize, augment, merge)
rarely change pixels. :class:`PixelSource` gives, per output episode and
camera, what :meth:`~dockrl.datasets.lerobot.writer.DatasetWriter.add_episode`
takes:

- pixels unchanged (every frame kept, no flip): the source's encoded video
  segment (:class:`~dockrl.datasets.lerobot._video_files.SourceVideo`, adopted by the
  writer without decoding) or its PNG bytes, with the exact pixel histogram
  the source stores (``meta/dockrl_histograms.parquet``);
- pixels changed (frames dropped, or mirrored): the source frames decoded
  one at a time, filtered and flipped, which the writer encodes streaming
  (memory: a few frames, whatever the episode's length).

A source without stored histograms (e.g. written by lerobot) gets its
episode's histogram by decoding (no re-encode), unless the caller copies
its statistics (``copy_stats``; then the dataset statistics come from the
source's ``meta/stats.json``, correct only when the output has exactly the
source's frames).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from dockrl.datasets.lerobot._video_files import SourceVideo
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.stats import ImageHistogram, Stats
from dockrl.datasets.lerobot.tables import decode_png

NDArray = npt.NDArray[Any]


@dataclass
class Pixels:
    """One camera of one output episode: what the writer takes."""

    value: SourceVideo | NDArray | Iterator[NDArray]
    histogram: ImageHistogram | None = None
    stats: Stats | None = None

    @property
    def reused(self) -> bool:
        """True when the encoded pixels are taken over as they are."""
        return not isinstance(self.value, Iterator)


class PixelSource:
    """The visual features of a source dataset, per episode (see the module docstring)."""

    def __init__(self, reader: DatasetReader, *, copy_stats: bool = False) -> None:
        self.reader = reader
        self.keys = [k for k, f in reader.info.features.items() if f.is_visual]
        self.stored = bool(self.keys) and reader.episode_histograms(0) is not None
        self.copy_stats = copy_stats and not self.stored
        self._cache: tuple[int, dict[str, ImageHistogram]] | None = None

    def _histogram(self, index: int, key: str) -> ImageHistogram:
        if self._cache is None or self._cache[0] != index:
            self._cache = (index, {})
        cached = self._cache[1]
        if key not in cached:
            cached[key] = self.reader.compute_histogram(index, key)
        return cached[key].copy()

    def _frames(self, index: int, key: str, frames: dict[str, NDArray]) -> Iterator[NDArray]:
        if self.reader.info.features[key].is_video:
            yield from self.reader.iter_video_frames(index, key)
            return
        where = f"{self.reader.root}: episode {index}: {key}"
        for k, data in enumerate(frames[key]):
            yield decode_png(bytes(data), f"{where}: frame {k}")

    def episode(
        self,
        index: int,
        frames: dict[str, NDArray],
        keep: npt.NDArray[np.bool_] | None = None,
        *,
        flip: bool = False,
    ) -> dict[str, Pixels]:
        """The pixels of source episode ``index`` with frames ``keep`` (all if None).

        ``frames`` is the episode as read with ``decode_video=False,
        decode_images=False`` (image features as their encoded bytes).
        """
        out: dict[str, Pixels] = {}
        all_kept = keep is None or bool(np.all(keep))
        for key in self.keys:
            if all_kept and not flip:
                value: SourceVideo | NDArray
                if self.reader.info.features[key].is_video:
                    value = self.reader.source_video(index, key)
                else:
                    value = frames[key]
                if self.copy_stats:
                    out[key] = Pixels(value, stats=self.reader.episode_stats(index)[key])
                else:
                    out[key] = Pixels(value, histogram=self._histogram(index, key))
                continue
            out[key] = Pixels(_changed(self._frames(index, key, frames), keep, flip))
        return out

    def dataset_stats(self) -> dict[str, Stats]:
        """The source's dataset statistics of the visual features (for ``copy_stats``)."""
        return {k: self.reader.stats[k] for k in self.keys if k in self.reader.stats}


def _changed(
    frames: Iterator[NDArray], keep: npt.NDArray[np.bool_] | None, flip: bool
) -> Iterator[NDArray]:
    for k, frame in enumerate(frames):
        if keep is not None and not keep[k]:
            continue
        yield np.ascontiguousarray(frame[:, ::-1, :]) if flip else frame
