"""Recorded file hashes, page checksums and ``dockrl verify`` (issue 19, item 4)."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from dockrl.cli import app
from dockrl.datasets.lerobot.checksums import parse_records
from dockrl.datasets.lerobot.merge import merge_datasets
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.verify import verify_dataset
from dockrl.errors import DatasetError, DatasetIntegrityError
from tests.datasets.format_support import write_fixture_like

LEROBOT = Path(__file__).resolve().parents[2] / "fixtures" / "lerobot-0.4.4-written" / "video"
DATA = "data/chunk-000/file-000.parquet"
VIDEO = "videos/observation.images.head/chunk-000/file-000.mp4"


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_fixture_like(tmp_path_factory.mktemp("v") / "ds", lengths=(4, 5))


def _copy(src: Path, tmp_path: Path) -> Path:
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    return out


def _flip(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x01
    path.write_bytes(bytes(data))


def test_writer_records_every_data_and_video_file(written: Path) -> None:
    files = json.loads((written / "meta/dockrl.json").read_text())["files"]
    assert sorted(files) == [DATA, VIDEO]
    for rel, rec in files.items():
        content = (written / rel).read_bytes()
        assert rec == {"size": len(content), "sha256": hashlib.sha256(content).hexdigest()}
    # every data page carries a CRC32
    meta = pq.ParquetFile(written / DATA).metadata
    assert meta.num_row_groups == 2


def test_verify_ok_and_cli_line(written: Path) -> None:
    report = verify_dataset(written)
    assert (report.recorded, report.hashed, report.data_files, report.video_files) == (
        True,
        2,
        1,
        1,
    )
    result = CliRunner().invoke(app, ["verify", str(written)])
    assert result.exit_code == 0
    assert result.output.strip() == (
        f"{written}: ok: 2 file(s) match the size and sha256 recorded at write time;"
        " 1 data file(s) read back with their page checksums"
    )


@pytest.mark.parametrize("rel", [DATA, VIDEO])
def test_a_flipped_byte_is_one_line_naming_the_file(
    written: Path, tmp_path: Path, rel: str
) -> None:
    ds = _copy(written, tmp_path)
    _flip(ds / rel, (ds / rel).stat().st_size // 2)
    with pytest.raises(DatasetIntegrityError, match=rf"{rel}: sha256 \w+\.\.\. differs from"):
        verify_dataset(ds)
    result = CliRunner().invoke(app, ["verify", str(ds)])
    assert result.exit_code == 1
    assert f"{ds / rel}: sha256 " in str(result.exception)


def test_reader_checks_a_data_file_before_reading_it(written: Path, tmp_path: Path) -> None:
    ds = _copy(written, tmp_path)
    _flip(ds / DATA, 4)  # the first page header: no page checksum would see it
    reader = DatasetReader(ds)
    with pytest.raises(DatasetIntegrityError, match=rf"{DATA}: sha256 .* changed since"):
        reader.episode(0, decode_video=False)
    with pytest.raises(DatasetIntegrityError, match=rf"{DATA}: sha256"):
        reader.table(["observation.state"])


def test_truncated_missing_and_unrecorded_files(written: Path, tmp_path: Path) -> None:
    ds = _copy(written, tmp_path)
    video = ds / VIDEO
    video.write_bytes(video.read_bytes()[:-10])
    with pytest.raises(DatasetIntegrityError, match=r"file-000.mp4: \d+ bytes, but \d+ were"):
        verify_dataset(ds)
    side_path = ds / "meta/dockrl.json"
    side = json.loads(side_path.read_text())
    del side["files"][VIDEO]
    side_path.write_text(json.dumps(side))
    with pytest.raises(DatasetIntegrityError, match=r"file-000.mp4: used by meta/episodes but"):
        verify_dataset(ds)
    side["files"]["data/chunk-000/gone.parquet"] = side["files"][DATA]
    side["files"][VIDEO] = {"size": 1, "sha256": "0" * 64}
    side_path.write_text(json.dumps(side))
    with pytest.raises(DatasetIntegrityError, match=r"gone.parquet: missing \(recorded in"):
        verify_dataset(ds)


@pytest.mark.parametrize(
    ("entry", "problem"),
    [
        ({"size": -1, "sha256": "0" * 64}, r"expected \{size: bytes, sha256: 64 hex digits\}"),
        ({"size": 3, "sha256": "xyz"}, r"expected \{size"),
        ("nope", r"expected \{size"),
    ],
)
def test_malformed_records_are_refused(entry: object, problem: str) -> None:
    with pytest.raises(DatasetError, match=rf"where.data/x: {problem}"):
        parse_records({"data/x": entry}, "where")
    with pytest.raises(DatasetError, match=r"'\.\./x': not a path inside the dataset"):
        parse_records({"../x": {"size": 1, "sha256": "0" * 64}}, "where")
    with pytest.raises(DatasetError, match=r"where: expected an object"):
        parse_records([], "where")


def test_lerobot_written_dataset_is_checked_as_far_as_possible(tmp_path: Path) -> None:
    report = verify_dataset(LEROBOT)
    assert not report.recorded
    assert (report.hashed, report.data_files, report.video_files) == (0, 1, 1)
    assert "no file hashes recorded" in report.summary()
    assert "a flipped byte in a video" in report.summary()
    ds = _copy(LEROBOT, tmp_path)
    (ds / VIDEO).write_bytes(b"not a video at all")
    with pytest.raises(DatasetError, match=r"file-000.mp4: cannot read video stream info"):
        verify_dataset(ds)


def test_merge_records_adopted_videos_and_refuses_a_rotten_source(
    written: Path, tmp_path: Path
) -> None:
    merged = merge_datasets([written, written], tmp_path / "m").output
    assert verify_dataset(merged).hashed == 2  # one data file, the source video adopted once
    files = parse_records(json.loads((merged / "meta/dockrl.json").read_text())["files"], "m")
    source = parse_records(json.loads((written / "meta/dockrl.json").read_text())["files"], "w")
    assert files[VIDEO] == source[VIDEO]
    assert files[DATA] != source[DATA]  # rewritten: the episode indices changed
    ds = _copy(written, tmp_path)
    _flip(ds / VIDEO, 100)
    with pytest.raises(DatasetIntegrityError, match=r"file-000.mp4: sha256 .* its dataset"):
        merge_datasets([ds], tmp_path / "m2")
    assert not (tmp_path / "m2").exists()


def test_hub_commit_refuses_a_file_that_changed(written: Path, tmp_path: Path) -> None:
    from dockrl.datasets.hub.store import Hub

    hub = Hub(tmp_path / "hub")
    ds = _copy(written, tmp_path)
    _flip(ds / DATA, 200)
    with pytest.raises(DatasetIntegrityError, match=rf"{DATA}: sha256 .* changed since"):
        hub.commit("lab/a", ds, message="rotten")
    assert "lab/a" not in hub.repos()
    rev = hub.commit("lab/a", written, message="good")
    out = hub.checkout(rev.spec, tmp_path / "out")
    assert verify_dataset(out).hashed == 2
