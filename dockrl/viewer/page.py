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
from dockrl.errors import ViewerError
from dockrl.io.atomic import atomic_file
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
    return json.dumps(obj, allow_nan=False, ensure_ascii=False).replace("<", "\\u003c")


def _url(path: Path, base: Path) -> str:
    return quote(Path(os.path.relpath(path, base)).as_posix())


def default_out(spec: str, root: Path) -> Path:
    """``DATASET.view`` beside a dataset directory; ``./NAME.view`` for a hub reference."""
    if Path(spec).expanduser().is_dir():
        return root.parent / f"{root.name}.view"
    return Path(f"{spec.partition('@')[0].replace('/', '-')}.view")


def _prepare_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        msg = f"{out}: out: exists and is not a directory"
        raise ViewerError(msg)
    if out.is_dir() and any(out.iterdir()):
        index = out / "index.html"
        head = index.read_text(encoding="utf-8", errors="replace")[:2000] if index.is_file() else ""
        if GENERATOR not in head:
            msg = f"{out}: out: not empty and not a dockrl viewer; choose another directory"
            raise ViewerError(msg)
        for sub in ("frames", "videos"):
            shutil.rmtree(out / sub, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)


def write_viewer(
    dataset: str | Path,
    out: str | Path | None = None,
    *,
    episodes: Sequence[int] | None = None,
    copy_videos: bool = False,
    hub: Hub | None = None,
) -> ViewerResult:
    """Write ``OUT/index.html`` for a dataset directory or a hub reference ``org/name[@rev]``."""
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
    _prepare_out(out_dir)
    layout = dataset_layout(reader.info, reader.metadata)
    ingest = ingest_index(root, reader.metadata)
    copied: dict[Path, Path] = {}
    frames_written = 0

    def video_source(key: str, path: Path) -> str:
        if not copy_videos:
            return _url(path, out_dir)
        dest = out_dir / "videos" / path.relative_to(root / "videos")
        if path not in copied:
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, dest)
            copied[path] = dest
        return _url(dest, out_dir)

    def image_sink_for(index: int) -> Any:
        def sink(key: str, k: int, data: bytes) -> str:
            nonlocal frames_written
            dest = out_dir / "frames" / key / f"episode-{index:06d}" / f"{k:06d}.png"
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(data)
            frames_written += 1
            return _url(dest, out_dir)

        return sink

    head, marker, tail = template().partition(DATA_MARKER)
    if not marker:  # pragma: no cover - the packaged template has it
        msg = "dockrl/viewer/viewer.html: template has no data marker"
        raise ViewerError(msg)
    name = f"{spec} ({hub_info['repo']}@{hub_info['id'][:12]})" if hub_info else root.resolve().name
    record = dataset_record(reader, layout, name=name, ingest=ingest)
    record["hub"] = hub_info
    if ingest is not None:
        record["ingest"]["report"] = _url(ingest.path, out_dir)
    final = out_dir / "index.html"
    with atomic_file(final, "w") as fh:
        fh.write(head.replace("{{title}}", _html_text(f"dockrl view: {name}")))
        for i in chosen:
            ep = episode_record(
                reader,
                layout,
                i,
                video_source=video_source,
                image_sink=image_sink_for(i),
                ingest=ingest,
            )
            record["episodes"].append(episode_summary(ep, reader.info.fps))
            _write_script(fh, EPISODE_ID.format(index=i), ep)
        _write_script(fh, DATASET_ID, record)
        fh.write(tail)
    return ViewerResult(
        index_html=final,
        dataset=root,
        episodes=chosen,
        copied_videos=sorted(copied.values()),
        image_frames=frames_written,
    )


def _html_text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _write_script(fh: IO[str], element_id: str, obj: Any) -> None:
    fh.write(f'<script type="application/json" id="{element_id}">')
    fh.write(script_json(obj))
    fh.write("</script>\n")
