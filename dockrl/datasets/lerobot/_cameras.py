"""The writer's cameras: every video feature's files, and the current episode's place in them.

:class:`~dockrl.datasets.lerobot.writer.DatasetWriter` holds one :class:`Cameras`;
each video feature has its own
:class:`~dockrl.datasets.lerobot._video_files.CameraFiles` (its encoder settings
from ``camera_video``, else the writer's). An episode whose frames a camera
encodes itself starts there (:meth:`Cameras.start`) and ends ``n / fps`` later
(:meth:`Cameras.own_span`); a reused segment is adopted whole
(:meth:`Cameras.adopt`). At ``finalize`` the first file of each camera gives
the video info of its feature (:meth:`Cameras.with_video_info`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

from dockrl.datasets.lerobot._video_files import CameraFiles, SourceVideo, Span
from dockrl.datasets.lerobot.checksums import FileRecord
from dockrl.datasets.lerobot.info import DatasetInfo, Feature
from dockrl.datasets.lerobot.video import VideoConfig, VideoEncoder, probe_video_info
from dockrl.errors import DatasetError


class Cameras:
    """The video files of the features ``features`` (all of them videos)."""

    def __init__(
        self,
        root: Path,
        tmp: Path,
        info: DatasetInfo,
        features: Mapping[str, Feature],
        config: VideoConfig,
        camera_video: Mapping[str, VideoConfig],
    ) -> None:
        self.root = root  # the dataset being written (named in errors)
        self.fps = info.fps
        self.files = {
            k: CameraFiles(
                tmp,
                k,
                info.video_file,
                width=feat.shape[1],
                height=feat.shape[0],
                fps=info.fps,
                config=camera_video.get(k, config),
                chunks_size=info.chunks_size,
                file_size_mb=info.video_files_size_in_mb,
            )
            for k, feat in features.items()
        }
        #: where the current episode starts in each camera encoding it itself
        self.starts: dict[str, Span] = {}

    def roll(self) -> None:
        """The next episode starts new files (instead of appending to the open ones)."""
        for camera in self.files.values():
            camera.roll = True

    def new_episode(self) -> None:
        """Forget the current episode's starts."""
        self.starts = {}

    def start(self, keys: Iterable[str]) -> None:
        """The current episode's frames of ``keys`` are encoded into their own files."""
        for key in keys:
            chunk, file, t0 = self.files[key].start_own()
            self.starts[key] = Span(chunk, file, t0, t0)

    def own_span(self, key: str, n: int) -> Span:
        """The span of this episode's ``n`` frames in ``key``'s own (encoded) video file."""
        s = self.starts[key]
        return Span(s.chunk, s.file, s.from_timestamp, s.from_timestamp + n / self.fps)

    def encoder(self, key: str) -> VideoEncoder:
        """The open encoder of ``key`` (after :meth:`start`)."""
        encoder = self.files[key].encoder
        if encoder is None:  # pragma: no cover - opened by start
            raise DatasetError(f"{self.root}: {key}: no open video file")
        return encoder

    def adopt(self, key: str, source: SourceVideo) -> Span:
        """Take over a source segment of ``key`` as it is; its span in the output."""
        return self.files[key].adopt(source)

    def with_video_info(self, features: dict[str, Feature]) -> None:
        """Add each camera's probed video info (of its first file) to ``features``."""
        for key, camera in self.files.items():
            feat = features[key]
            info = probe_video_info(camera.first_file)
            features[key] = Feature(feat.dtype, feat.shape, feat.names, info)

    def records(self) -> dict[Path, FileRecord]:
        """Every video file's size and SHA-256."""
        out: dict[Path, FileRecord] = {}
        for camera in self.files.values():
            out.update(camera.records())
        return out

    def close(self) -> None:
        for camera in self.files.values():
            camera.close()

    def abort(self) -> None:
        for camera in self.files.values():
            camera.abort()
