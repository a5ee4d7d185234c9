"""Write the dataset viewer: one self-contained ``index.html`` for ``file://``.

:func:`write_viewer` streams the page: the template's head, then one
``<script type="application/json" id="dockrl-episode-N">`` per episode as it
is read (the page parses only the episode on screen), then the dataset
object (``id="dockrl-dataset"``: layout, episode list, lineage, ingest
summary) and the template's script. Memory follows one episode. Videos are
never decoded: the page points a ``<video>`` at the dataset's MP4 (a path
relative to the page) and plays the episode's span of it; ``copy_videos``
copies the files beside the page instead (always for a hub reference,
whose checkout is a cache). Image-mode frames are written as the PNG bytes
stored in the parquet, under ``frames/``. No network: no external URL is
referenced anywhere.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import IO, Any
from urllib.parse import quote

from dockrl.datasets.hub.store import Hub, resolve_dataset
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import ViewerError
from dockrl.io.atomic import atomic_file
from dockrl.io.display import mark_controls
from dockrl.io.oserrors import reraise_as
from dockrl.io.outputs import refuse_overlap
from dockrl.viewer.data import (
    dataset_layout,
    dataset_record,
    episode_record,
    episode_summary,
    hub_record,
    ingest_index,
    open_reader,
    select_episodes,
)

#: The marker in the template where the data scripts go.
DATA_MARKER = "<!-- dockrl:data -->"
#: The generator tag that marks a directory as a viewer dockrl may overwrite.
GENERATOR = '<meta name="generator" content="dockrl view">'
#: Written first into a viewer directory: a failed or killed view's leftovers are
#: still recognised as a viewer (and replaced) by the next run.
VIEW_MARKER = ".dockrl-view"
DATASET_ID = "dockrl-dataset"
EPISODE_ID = "dockrl-episode-{index}"


@dataclass(frozen=True)
class ViewerResult:
    """What :func:`write_viewer` wrote."""

    index_html: Path
    dataset: Path
    episodes: list[int]
    copied_videos: list[Path]
    image_frames: int


def template() -> str:
    """The page template (package data ``viewer.html``)."""
    return (resources.files("dockrl.viewer") / "viewer.html").read_text(encoding="utf-8")


def script_json(obj: Any) -> str:
    """JSON safe inside ``<script>``: ``<`` escaped, NaN refused.

    >>> script_json({"a": "</script>"})
    '{"a": "\\\\u003c/script>"}'
    """
    text = json.dumps(obj, allow_nan=False, ensure_ascii=False).replace("<", "\\u003c")
    return mark_controls(text)  # a bidi override in a recording's string is shown, not obeyed


def _url(path: Path, base: Path) -> str:
    return quote(Path(os.path.relpath(path, base)).as_posix())


def default_out(spec: str, root: Path) -> Path:
    """``DATASET.view`` beside a dataset directory; ``./NAME.view`` for a hub reference."""
    if Path(spec).expanduser().is_dir():
        return root.parent / f"{root.name}.view"
    return Path(f"{spec.partition('@')[0].replace('/', '-')}.view")


def _inside_videos(path: Path, root: Path) -> Path:
    """``path`` relative to ``root/videos``; ViewerError for a ``video_path`` that leads
    out of it (``..`` in ``meta/info.json``): nothing outside the dataset is copied."""
    base = Path(os.path.realpath(root / "videos"))
    real = Path(os.path.realpath(path))
    if base not in real.parents:
        msg = f"{root}: meta/info.json: video_path: {path} is outside {root / 'videos'}"
        raise ViewerError(msg)
    return real.relative_to(base)


def _prepare_out(out: Path) -> None:
    """Make ``out`` ready for a new page: absent, empty, or a dockrl viewer (its page, or
    the :data:`VIEW_MARKER` of a view that failed or was killed before its page).

    The old page goes first, then its ``frames/``, ``videos/`` and a killed writer's
    ``.index.html.*.tmp``, so a view that fails part way leaves no page that points
    at missing files. The marker is written before anything else.
    """
    if out.exists() and not out.is_dir():
        msg = f"{out}: out: exists and is not a directory"
        raise ViewerError(msg)
    if out.is_dir() and any(out.iterdir()):
        index = out / "index.html"
        head = index.read_text(encoding="utf-8", errors="replace")[:2000] if index.is_file() else ""
        if GENERATOR not in head and not (out / VIEW_MARKER).is_file():
            msg = f"{out}: out: not empty and not a dockrl viewer; choose another directory"
            raise ViewerError(msg)
        index.unlink(missing_ok=True)
        for sub in ("frames", "videos"):
            shutil.rmtree(out / sub, ignore_errors=True)
        for stale in out.glob(".index.html.*.tmp"):
            stale.unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / VIEW_MARKER).write_text(GENERATOR + "\n", encoding="utf-8")


def write_viewer(
    dataset: str | Path,
    out: str | Path | None = None,
    *,
    episodes: Sequence[int] | None = None,
    copy_videos: bool = False,
    hub: Hub | None = None,
) -> ViewerResult:
    """Write ``OUT/index.html`` for a dataset directory or a hub reference ``org/name[@rev]``.

    An OSError (disk full, permissions) is a ViewerError naming ``OUT``; a view that
    fails leaves no page (the next run replaces what it left).
    """
    spec = str(dataset)
    is_dir = Path(spec).expanduser().is_dir()
    root = resolve_dataset(spec, hub)
    hub_info: dict[str, Any] | None = None
    if not is_dir:
        hub_info = hub_record(hub or Hub(), spec)
        copy_videos = True
    reader = open_reader(root)
    chosen = select_episodes(episodes, reader.num_episodes)
    out_dir = Path(out) if out is not None else default_out(spec, root)
    refuse_overlap(out_dir, [root, *([hub.root] if hub is not None else [])])
    name = f"{spec} ({hub_info['repo']}@{hub_info['id'][:12]})" if hub_info else root.resolve().name
    with reraise_as(ViewerError, out_dir):
        _prepare_out(out_dir)
        files = _PageFiles(root, out_dir, copy_videos)
        final = _write_page(reader, files, chosen, name, hub_info)
    return ViewerResult(
        index_html=final,
        dataset=root,
        episodes=chosen,
        copied_videos=sorted(files.copied.values()),
        image_frames=files.frames_written,
    )


class _PageFiles:
    """The files a page refers to: the dataset's videos (or copies beside the page)
    and image-mode frames written under ``frames/``."""

    def __init__(self, root: Path, out_dir: Path, copy_videos: bool) -> None:
        self.root, self.out_dir, self.copy_videos = root, out_dir, copy_videos
        self.copied: dict[Path, Path] = {}
        self.frames_written = 0

    def video_source(self, key: str, path: Path) -> str:
        if not self.copy_videos:
            return _url(path, self.out_dir)
        dest = self.out_dir / "videos" / _inside_videos(path, self.root)
        if path not in self.copied:
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, dest)
            self.copied[path] = dest
        return _url(dest, self.out_dir)

    def image_sink_for(self, index: int) -> Any:
        def sink(key: str, k: int, data: bytes) -> str:
            dest = self.out_dir / "frames" / key / f"episode-{index:06d}" / f"{k:06d}.png"
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(data)
            self.frames_written += 1
            return _url(dest, self.out_dir)

        return sink


def _write_page(
    reader: DatasetReader,
    files: _PageFiles,
    chosen: Sequence[int],
    name: str,
    hub_info: dict[str, Any] | None,
) -> Path:
    head, marker, tail = template().partition(DATA_MARKER)
    if not marker:  # pragma: no cover - the packaged template has it
        msg = "dockrl/viewer/viewer.html: template has no data marker"
        raise ViewerError(msg)
    layout = dataset_layout(reader.info, reader.metadata)
    ingest = ingest_index(files.root, reader.metadata)
    record = dataset_record(reader, layout, name=name, ingest=ingest)
    record["hub"] = hub_info
    if ingest is not None:
        record["ingest"]["report"] = _url(ingest.path, files.out_dir)
    final = files.out_dir / "index.html"
    with atomic_file(final, "w") as fh:
        fh.write(head.replace("{{title}}", _html_text(f"dockrl view: {name}")))
        for i in chosen:
            ep = episode_record(
                reader,
                layout,
                i,
                video_source=files.video_source,
                image_sink=files.image_sink_for(i),
                ingest=ingest,
            )
            record["episodes"].append(episode_summary(ep, reader.info.fps))
            _write_script(fh, EPISODE_ID.format(index=i), ep)
        _write_script(fh, DATASET_ID, record)
        fh.write(tail)
    return final


def _html_text(text: str) -> str:
    escaped = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return mark_controls(escaped)


def _write_script(fh: IO[str], element_id: str, obj: Any) -> None:
    fh.write(f'<script type="application/json" id="{element_id}">')
    fh.write(script_json(obj))
    fh.write("</script>\n")
