"""Compressed rosbag2 bags: zstd per message or per file, sqlite3 and MCAP storage, split bags.

Bags are made two ways: by rosbags' own rosbag2 writer (``set_compression``), and
by compressing bags as rosbag2's format specifies (``tests/ros_builders.py``:
``compress_bag_files`` / ``compress_db3_messages``), the latter also on copies of
real corpus bags in ``tmp_path``. Each hand-made one is checked by reading it
back with rosbags' reader (which implements rosbag2 compression itself).
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from dockrl.datasets.recordings.compression import (
    Decompressed,
    check_compression,
    decompress_message,
    inner_head,
)
from dockrl.datasets.recordings.inspect import format_summary, summarize
from dockrl.datasets.recordings.open import open_recording, recording_kind
from dockrl.errors import BagFormatError
from tests.ros_builders import (
    CMD,
    POSE,
    compress_bag_files,
    compress_db3_messages,
    turtle_messages,
    write_rosbag2,
)


def _listing(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _values(path: Path, topics: list[str], **kw: object) -> list[tuple[str, int, float]]:
    with open_recording(path, **kw) as rec:  # type: ignore[arg-type]
        return [
            (m.topic, m.log_time, float(m.decode().x if m.topic == POSE else m.decode().linear.x))
            for m in rec.iter_messages(topics)
        ]


def _rosbags_count(bag: Path) -> int:
    """Messages read by rosbags' own rosbag2 reader (an independent check)."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return sum(1 for _ in reader.messages())


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
@pytest.mark.parametrize("mode", ["message", "file"])
def test_rosbags_written_compressed_bags_read_as_the_plain_one(
    tmp_path: Path, storage: str, mode: str
) -> None:
    msgs = turtle_messages(1.0)
    plain = write_rosbag2(tmp_path / "plain", msgs, storage=storage)
    bag = write_rosbag2(tmp_path / "z", msgs, storage=storage, compression=mode)
    before = _listing(bag)
    (tmp_path / "scratch").mkdir()
    got = _values(bag, [POSE, CMD], scratch=tmp_path / "scratch")
    assert got == _values(plain, [POSE, CMD]) and len(got) == 55
    assert _listing(bag) == before  # the input is only read
    assert list((tmp_path / "scratch").iterdir()) == []  # the decompressed copy is gone
    with open_recording(bag) as rec:
        assert rec.compression == f"zstd ({mode})"  # type: ignore[attr-defined]
        assert rec.format == f"rosbag2-{'sqlite' if storage == 'sqlite3' else 'mcap'}"


def test_hand_compressed_split_bag_is_one_recording(tmp_path: Path) -> None:
    msgs = turtle_messages(2.0)
    half = len(msgs) // 2
    a = write_rosbag2(tmp_path / "a", msgs[:half])
    b = write_rosbag2(tmp_path / "b", msgs[half:])
    split = tmp_path / "split"
    split.mkdir()
    shutil.copy(next(a.glob("*.db3")), split / "split_0.db3")
    shutil.copy(next(b.glob("*.db3")), split / "split_1.db3")
    text = (a / "metadata.yaml").read_text().replace("- a.db3", "- split_0.db3\n  - split_1.db3")
    (split / "metadata.yaml").write_text(text)
    compress_bag_files(split)
    assert sorted(p.name for p in split.iterdir()) == [
        "metadata.yaml",
        "split_0.db3.zstd",
        "split_1.db3.zstd",
    ]
    assert _rosbags_count(split) == len(msgs)
    times = [t for _, t, _ in _values(split, [POSE, CMD])]
    assert times == [m.log_time for m in msgs]


def test_file_mode_listed_by_uncompressed_name_finds_the_zstd_file(tmp_path: Path) -> None:
    bag = compress_bag_files(write_rosbag2(tmp_path / "b", turtle_messages(0.4)))
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace("b.db3.zstd", "b.db3"))
    assert len(_values(bag, [POSE])) == 20


@pytest.mark.parametrize("mode", ["message", "file"])
def test_lone_compressed_storage_files_are_recognised_by_content(tmp_path: Path, mode: str) -> None:
    bag = write_rosbag2(tmp_path / "z", turtle_messages(0.4), compression=mode)
    storage = next(p for p in bag.iterdir() if p.name != "metadata.yaml")
    lone = tmp_path / ("lone.bin" if mode == "file" else "lone.db3")
    shutil.copy(storage, lone)  # a file-mode one under a name that says nothing
    assert recording_kind(lone) == "rosbag2"
    with open_recording(lone) as rec:
        assert rec.compression == f"zstd ({mode})"  # type: ignore[attr-defined]
        msgs = list(rec.iter_messages([POSE]))
        assert len(msgs) == 20 and {m.path for m in msgs} == {str(lone)}
        assert msgs[3].decode().x == pytest.approx(1.03)


def test_inspect_names_the_compression_and_reads_real_cdr_headers(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "z", turtle_messages(0.4), compression="message")
    summary = summarize(bag)
    assert summary.compression == "zstd (message)"
    assert summary.to_dict()["compression"] == "zstd (message)"
    assert {t.cdr_header for t in summary.topics} == {"CDR_LE"}  # not 0x28b5, the zstd magic
    assert (
        format_summary(summary)
        .splitlines()[0]
        .startswith(f"{bag}  (rosbag2-sqlite, zstd (message) compression, ")
    )
    plain = summarize(write_rosbag2(tmp_path / "p", turtle_messages(0.4)))
    assert plain.compression is None and "compression" not in format_summary(plain)


# --- real corpus bags, compressed as rosbag2 specifies (copies in tmp_path) ----------
@pytest.mark.parametrize("how", ["file", "message"])
@pytest.mark.parametrize(
    ("folder", "topic", "count"),
    [("ros2-db3-evo-tf", "/tf", 517), ("ros2-db3-inorbit-sensors", "/my_temperature", 17)],
)
def test_corpus_bags_compressed_read_the_same(
    corpus: Path, tmp_path: Path, how: str, folder: str, topic: str, count: int
) -> None:
    copy = tmp_path / folder
    shutil.copytree(corpus / folder, copy)
    (compress_bag_files if how == "file" else compress_db3_messages)(copy)
    assert _rosbags_count(copy) == _rosbags_count(corpus / folder)  # rosbags agrees
    with open_recording(corpus / folder) as rec:
        want = [(m.log_time, repr(m.decode())) for m in rec.iter_messages([topic])]
    with open_recording(copy) as rec:
        got = [(m.log_time, repr(m.decode())) for m in rec.iter_messages([topic])]
    assert got == want and len(got) == count


# --- errors ------------------------------------------------------------------------
def test_compression_errors_name_the_file() -> None:
    with pytest.raises(BagFormatError, match=r"m\.yaml: compression_mode: unknown mode 'x'"):
        check_compression(Path("m.yaml"), "x", "zstd")
    with pytest.raises(BagFormatError, match=r"compression_format: unsupported format 'bz2'"):
        check_compression(Path("m.yaml"), "FILE", "bz2")
    assert check_compression(Path("m.yaml"), "MESSAGE", "zstd") == "message"
    assert check_compression(Path("m.yaml"), "", "") is None
    with pytest.raises(BagFormatError, match=r"b\.db3: topic /t: corrupt zstd message payload"):
        decompress_message("b.db3", "/t", b"\x28\xb5\x2f\xfd\x00garbage")


def test_corrupt_zstd_file_is_one_error_and_leaves_no_temporary(tmp_path: Path) -> None:
    bad = tmp_path / "x.db3.zstd"
    bad.write_bytes(b"\x28\xb5\x2f\xfd" + bytes(range(256)) * 4)
    scratch = tmp_path / "scratch"
    with pytest.raises(BagFormatError, match=r"x\.db3\.zstd: corrupt zstd file"):
        inner_head(bad)
    with pytest.raises(BagFormatError, match=r"x\.db3\.zstd: corrupt zstd file"):
        Decompressed(bad, scratch)
    with pytest.raises(BagFormatError, match=r"x\.db3\.zstd: corrupt zstd file"):
        open_recording(bad, scratch=scratch)
    assert list(scratch.iterdir()) == []


def test_zstd_of_something_else_names_the_input_not_the_copy(tmp_path: Path) -> None:
    import zstandard

    bad = tmp_path / "y.db3.zstd"
    bad.write_bytes(zstandard.ZstdCompressor().compress(b"SQLite format 3\x00" + bytes(300)))
    with pytest.raises(BagFormatError, match=r"y\.db3\.zstd: ") as info:
        open_recording(bad, scratch=tmp_path / "s")
    assert "dockrl-unzstd" not in str(info.value)


def test_message_payloads_stay_within_the_chunk_cap() -> None:
    import zstandard

    from dockrl.datasets.recordings.limits import Limits
    from dockrl.errors import LimitError

    big = zstandard.ZstdCompressor().compress(bytes(3 * 2**20))  # declares 3 MiB
    small = Limits(max_chunk_mb=1)
    with pytest.raises(LimitError, match=r"b\.db3: topic /t: zstd message payload: declares 3\.0"):
        decompress_message("b.db3", "/t", big, small)
    assert len(decompress_message("b.db3", "/t", big)) == 3 * 2**20  # the default cap: 512 MiB
    stream = zstandard.ZstdCompressor(write_content_size=False).compressobj()
    unsized = stream.compress(bytes(3 * 2**20)) + stream.flush()
    assert zstandard.frame_content_size(unsized) == -1
    with pytest.raises(LimitError, match=r"payload: declares no size and inflates past the limit"):
        decompress_message("b.db3", "/t", unsized, small)
    assert decompress_message("b.db3", "/t", unsized) == bytes(3 * 2**20)
