"""The video files of a dataset being written: own encoders and adopted source files.

Each camera has one sequence of files ``videos/<key>/chunk-CCC/file-FFF.mp4``
numbered in the order they are allocated (``chunks_size`` files per chunk).
Two kinds share the sequence:

- **own** files, encoded by :class:`~dockrl.datasets.lerobot.video.VideoEncoder`:
  episodes are appended one after the other until the file reaches the size
  limit, then the next episode opens a new file;
- **adopted** files, a source dataset's encoded video taken over unchanged
  (hard-linked, copied where links fail, see
  :func:`~dockrl.datasets.lerobot.video.link_or_copy`): episodes that reference a
  :class:`SourceVideo` segment keep its timestamps, and the file gets the
  next free index the first time one of its segments is used.

So a stage whose pixels do not change never decodes them, and its output
files are byte-identical to the source's. :meth:`CameraFiles.records` gives
each file's size and SHA-256 for the sidecar; an adopted file whose source
recorded one must still match it (else
:class:`~dockrl.errors.DatasetIntegrityError` naming the source file: a
rotten input is not blessed with a new record).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from dockrl.datasets.lerobot.checksums import FileRecord, file_record
from dockrl.datasets.lerobot.video import VideoConfig, VideoEncoder, link_or_copy
from dockrl.errors import DatasetIntegrityError


@dataclass(frozen=True)
class SourceVideo:
    """An episode's frames of one camera inside an existing (source) video file."""

    path: Path
    from_timestamp: float
    to_timestamp: float
    #: the file's size and SHA-256 recorded by its dataset (None: not recorded)
    record: FileRecord | None = None


@dataclass(frozen=True)
class Span:
    """Where an episode's frames are in the output: file (chunk, index) and times."""

    chunk: int
    file: int
    from_timestamp: float
    to_timestamp: float


def file_position(n: int, chunks_size: int) -> tuple[int, int]:
    """(chunk, file) of the ``n``-th file of a camera.

    >>> file_position(0, 1000), file_position(1001, 1000)
    ((0, 0), (1, 1))
    """
    return divmod(n, chunks_size)


class CameraFiles:
    """The files of one camera (see the module docstring)."""

    def __init__(
        self,
        root: Path,
        key: str,
        path_of: Callable[[str, int, int], str],
        *,
        width: int,
        height: int,
        fps: int,
        config: VideoConfig,
        chunks_size: int,
        file_size_mb: float,
    ) -> None:
        self.root = root
        self.key = key
        self._path_of = path_of
        self.width, self.height, self.fps = width, height, fps
        self.config = config
        self.chunks_size = chunks_size
        self.file_size_mb = file_size_mb
        self.allocated = 0
        self.encoder: VideoEncoder | None = None
        self._encoder_pos = (0, 0)
        self.adopted: dict[Path, tuple[int, int]] = {}
        #: output path of an adopted file -> (its source, the source's record)
        self._sources: dict[Path, tuple[Path, FileRecord | None]] = {}
        self.files: list[Path] = []
        #: the next :meth:`start_own` opens a new file whatever the size
        self.roll = False

    def _allocate(self) -> tuple[tuple[int, int], Path]:
        pos = file_position(self.allocated, self.chunks_size)
        self.allocated += 1
        path = self.root / self._path_of(self.key, *pos)
        self.files.append(path)
        return pos, path

    def start_own(self) -> tuple[int, int, float]:
        """Open (or roll over) the own encoder for a new episode; (chunk, file, t0)."""
        enc = self.encoder
        full = enc is not None and (self.roll or enc.size_in_mb >= self.file_size_mb)
        if enc is not None and enc.frames > 0 and full:
            enc.close()
            self.encoder = None
        self.roll = False
        if self.encoder is None:
            self._encoder_pos, path = self._allocate()
            self.encoder = VideoEncoder(
                path, width=self.width, height=self.height, fps=self.fps, config=self.config
            )
        chunk, file = self._encoder_pos
        return chunk, file, self.encoder.frames / self.fps

    def adopt(self, source: SourceVideo) -> Span:
        """The span of a source segment, its file linked into the output on first use."""
        src = source.path.resolve()
        pos = self.adopted.get(src)
        if pos is None:
            pos, path = self._allocate()
            link_or_copy(src, path)
            self.adopted[src] = pos
            self._sources[path] = (src, source.record)
        return Span(pos[0], pos[1], source.from_timestamp, source.to_timestamp)

    def close(self) -> None:
        """Finish the own encoder's file."""
        if self.encoder is not None:
            self.encoder.close()

    def abort(self) -> None:
        """Stop the own encoder (its file is discarded with the temporary directory)."""
        if self.encoder is not None:
            self.encoder.abort()

    def records(self) -> dict[Path, FileRecord]:
        """Each file's size and SHA-256 (call once the files are closed)."""
        out: dict[Path, FileRecord] = {}
        for path in self.files:
            rec = out[path] = file_record(path)
            src, expected = self._sources.get(path, (path, None))
            if expected is not None and expected != rec:
                msg = (
                    f"{src}: sha256 {rec.sha256[:12]}... ({rec.size} bytes) differs from the one"
                    f" its dataset recorded ({expected.sha256[:12]}..., {expected.size} bytes):"
                    " the source video changed since it was written"
                )
                raise DatasetIntegrityError(msg)
        return out

    @property
    def first_file(self) -> Path:
        """The first file (the one whose stream info goes to ``info.json``)."""
        return self.files[0]
