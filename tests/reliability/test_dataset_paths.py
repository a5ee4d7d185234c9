"""Nothing outside a dataset is read: its data and video paths must stay under its root.

Each probe takes the lerobot-written video fixture, puts a readable copy of its
files *outside* the dataset and points the dataset at that copy (``..`` in
``data_path`` or ``video_path``, an absolute ``video_path``, a ``videos/`` or
``data/`` directory that is a symlink out). Without the check the reader would
open the outside copy without complaint; with it, opening the dataset fails
with one line naming ``meta/info.json`` and the field, through the library and
through ``dockrl view``, and no viewer is written.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from dockrl.cli import main
from dockrl.datasets.lerobot.info import check_template
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import DatasetError, DatasetPathError
from tests.pipeline.stages.discretize_support import copy_fixture

VIDEO_TEMPLATE = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
DATA_TEMPLATE = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"


def set_info(ds: Path, key: str, value: str) -> None:
    """Rewrite one key of ``ds/meta/info.json``."""
    path = ds / "meta" / "info.json"
    info = json.loads(path.read_text(encoding="utf-8"))
    info[key] = value
    path.write_text(json.dumps(info, indent=4), encoding="utf-8")


def dotdot_data(tmp: Path, ds: Path) -> str:
    shutil.copytree(ds / "data", tmp / "outside" / "data")
    set_info(ds, "data_path", "../outside/" + DATA_TEMPLATE)
    return r"data_path: '\.\./outside/data/.*' climbs out of the dataset with '\.\.'"


def dotdot_video(tmp: Path, ds: Path) -> str:
    shutil.copytree(ds / "videos", tmp / "outside" / "videos")
    set_info(ds, "video_path", "videos/../../outside/" + VIDEO_TEMPLATE)
    return r"video_path: 'videos/\.\./\.\./outside/.*' climbs out of the dataset with '\.\.'"


def absolute_video(tmp: Path, ds: Path) -> str:
    shutil.copytree(ds / "videos", tmp / "outside" / "videos")
    set_info(ds, "video_path", str(tmp / "outside") + "/" + VIDEO_TEMPLATE)
    return r"video_path: '.*/outside/videos/.*' is absolute \(must be inside the dataset\)"


def symlinked_videos(tmp: Path, ds: Path) -> str:
    shutil.move(ds / "videos", tmp / "outside-videos")
    (ds / "videos").symlink_to(tmp / "outside-videos", target_is_directory=True)
    return r"video_path: videos/.*\.mp4 resolves to .*outside-videos/.*, outside the dataset"


def symlinked_data(tmp: Path, ds: Path) -> str:
    shutil.move(ds / "data", tmp / "outside-data")
    (ds / "data").symlink_to(tmp / "outside-data", target_is_directory=True)
    return r"data_path: data/chunk-000/file-000\.parquet resolves to .*outside-data/"


ESCAPES: dict[str, Callable[[Path, Path], str]] = {
    "dotdot-data_path": dotdot_data,
    "dotdot-video_path": dotdot_video,
    "absolute-video_path": absolute_video,
    "symlinked-videos-dir": symlinked_videos,
    "symlinked-data-dir": symlinked_data,
}


@pytest.mark.parametrize("case", list(ESCAPES))
def test_the_reader_refuses_a_path_outside_the_dataset(tmp_path: Path, case: str) -> None:
    ds = copy_fixture("video", tmp_path)
    pattern = ESCAPES[case](tmp_path, ds)
    info = ds / "meta" / "info.json"
    with pytest.raises(DatasetPathError, match=rf"^{info}: {pattern}"):
        DatasetReader(ds)


@pytest.mark.parametrize("case", list(ESCAPES))
def test_view_refuses_a_path_outside_the_dataset_in_one_line_and_writes_nothing(
    tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]
) -> None:
    ds = copy_fixture("video", tmp_path)
    ESCAPES[case](tmp_path, ds)
    out = tmp_path / "v"
    with pytest.raises(SystemExit) as exit_:
        main(["view", str(ds), "--out", str(out), "--copy-videos"])
    assert exit_.value.code != 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert f"{ds / 'meta' / 'info.json'}: " in lines[0]
    field = "data_path: " if "data" in case else "video_path: "
    assert field in lines[0], lines[0]
    assert "Traceback" not in lines[0]
    assert not out.exists()


def test_a_dataset_reached_through_a_symlink_still_opens(tmp_path: Path) -> None:
    ds = copy_fixture("video", tmp_path)
    link = tmp_path / "link"
    link.symlink_to(ds, target_is_directory=True)
    reader = DatasetReader(link)
    assert reader.num_episodes == 3
    assert reader.source_video(0, reader.info.video_keys[0]).path.is_file()


def test_a_symlink_that_stays_inside_the_dataset_is_read(tmp_path: Path) -> None:
    ds = copy_fixture("video", tmp_path)
    shutil.move(ds / "videos", ds / "meta" / "moved-videos")
    (ds / "videos").symlink_to(ds / "meta" / "moved-videos", target_is_directory=True)
    reader = DatasetReader(ds)
    assert reader.source_video(1, reader.info.video_keys[0]).path.is_file()


@pytest.mark.parametrize(
    ("template", "pattern"),
    [
        (
            "data/{chunk}/x.parquet",
            r"w\.json: data_path: 'data/\{chunk\}/x\.parquet' is not a path",
        ),
        ("data/{chunk_index:03d", r"w\.json: data_path: .* is not a path template"),
        ("..\\x\\{file_index}.parquet", r"w\.json: data_path: .* climbs out"),
        ("C:/x/{file_index}.parquet", r"w\.json: data_path: .* is absolute"),
    ],
)
def test_bad_templates_are_one_line_errors(template: str, pattern: str) -> None:
    with pytest.raises(DatasetError, match=pattern):
        check_template(template, "data_path", "w.json")


def test_the_default_templates_pass() -> None:
    check_template(DATA_TEMPLATE, "data_path", "w.json")
    check_template(VIDEO_TEMPLATE, "video_path", "w.json")
