"""Tests of dockrl.datasets.recordings.rosbag: ROS 1 bags and rosbag2 bags through rosbags."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.recordings.messages import get_field
from dockrl.datasets.recordings.rosbag import Ros1Bag, Rosbag2, read_bag_metadata
from dockrl.errors import BagFormatError, EncodingError, SourceError
from tests.ros_builders import (
    CMD,
    POSE,
    POSE_TYPE,
    T0,
    RosMsg,
    set_cdr_header,
    set_wal,
    turtle_messages,
    write_ros1,
    write_rosbag2,
)


def _listing(root: Path) -> dict[str, str]:
    """Every file under ``root`` with its sha256 (what must not change)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("compression", [None, "bz2", "lz4"])
def test_ros1_bag_decodes_with_its_own_definitions(tmp_path: Path, compression: str | None) -> None:
    msgs = turtle_messages(1.0)
    path = write_ros1(tmp_path / "t.bag", msgs, compression=compression)
    with Ros1Bag(path) as bag:
        assert bag.format == "ros1"
        assert bag.channels[POSE].schema_name == POSE_TYPE  # a custom type, from the bag
        assert bag.channels[POSE].message_count == 50 and bag.channels[CMD].message_count == 5
        got = list(bag.iter_messages([POSE, CMD]))
    assert [m.log_time for m in got] == [m.log_time for m in msgs]
    poses = [m for m in got if m.topic == POSE]
    np.testing.assert_allclose(
        [get_field(m.decode(), "x") for m in poses], 1 + 0.01 * np.arange(50)
    )
    cmds = [m.decode() for m in got if m.topic == CMD]
    assert [c.linear.x for c in cmds] == [0.0, 2.0, 0.0, 2.0, 0.0]


def test_ros1_unsorted_chunks_are_read_in_time_order(tmp_path: Path) -> None:
    msgs = turtle_messages(1.0)
    late_first = msgs[len(msgs) // 2 :] + msgs[: len(msgs) // 2]
    path = write_ros1(tmp_path / "u.bag", late_first, chunk_threshold=256)
    with Ros1Bag(path) as bag:
        times = [m.log_time for m in bag.iter_messages([POSE, CMD])]
        assert len(bag._reader.chunks) > 4  # several chunks, stored out of time order
    assert times == sorted(m.log_time for m in msgs)


def test_ros1_file_order_reads_as_stored_by_scanning(tmp_path: Path) -> None:
    msgs = turtle_messages(1.0)
    runs = msgs + [RosMsg(m.topic, m.log_time - 10**9, m.msgtype, m.values) for m in msgs]
    path = write_ros1(tmp_path / "t.bag", runs, chunk_threshold=512)  # the clock restarts
    with Ros1Bag(path) as bag:
        as_stored = [m.log_time for m in bag.iter_messages([POSE, CMD], order="file")]
        by_time = [m.log_time for m in bag.iter_messages([POSE, CMD])]
        assert bag.reader_warnings == []
    assert as_stored == [m.log_time for m in runs]
    assert by_time == sorted(m.log_time for m in runs)


def _patch_first(path: Path, marker: bytes, value: int) -> None:
    """Overwrite the uint32 after the first ``marker`` of ``path``."""
    data = bytearray(path.read_bytes())
    at = data.index(marker) + len(marker)
    data[at : at + 4] = value.to_bytes(4, "little")
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("compression", [None, "bz2", "lz4"])
def test_ros1_inconsistent_index_is_read_by_scanning_the_chunks(
    tmp_path: Path, compression: str | None
) -> None:
    from rosbags.rosbag1 import Reader

    msgs = turtle_messages(1.0)
    path = write_ros1(tmp_path / "i.bag", msgs, compression=compression, chunk_threshold=512)
    # the first index record's count no longer fits its size (count x 12), as in a 2010 bag
    _patch_first(path, b"\x0a\x00\x00\x00count=", 9999)
    with pytest.raises(AssertionError):
        Reader(path).open()  # the reference reader gives up
    with Ros1Bag(path) as bag:
        assert bag.channels[POSE].message_count == 50
        got = [(m.topic, m.log_time, m.decode()) for m in bag.iter_messages([POSE, CMD])]
        (warning,) = bag.reader_warnings
    assert [(t, s) for t, s, _ in got] == [(m.topic, m.log_time) for m in msgs]
    assert got[0][2].x == pytest.approx(1.0)
    assert warning.startswith("its index is damaged or inconsistent (AssertionError")
    assert "read by scanning its" in warning and "as `rosbag reindex` would" in warning


def test_ros1_bag_without_index_is_read_by_scanning(tmp_path: Path) -> None:
    path = write_ros1(tmp_path / "n.bag", turtle_messages(0.4))
    data = bytearray(path.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at : at + 8] = bytes(8)  # index_pos = 0: "not indexed" (a recording cut off)
    path.write_bytes(bytes(data))
    with Ros1Bag(path) as bag:
        assert len(list(bag.iter_messages([POSE]))) == 20
        assert "Bag is not indexed" in bag.reader_warnings[0]


def test_ros1_format_1_2_and_unscannable_bags_are_one_line(tmp_path: Path) -> None:
    old = tmp_path / "old.bag"
    old.write_bytes(b"#ROSBAG V1.2\n" + bytes(64))
    with pytest.raises(BagFormatError, match=r"old\.bag: ROS 1 bag format 1\.2 \(rosbag before"):
        Ros1Bag(old)
    from dockrl.datasets.recordings.open import open_recording

    with pytest.raises(BagFormatError, match=r"only format 2\.0 is read"):
        open_recording(old)
    cut = tmp_path / "cut.bag"
    whole = write_ros1(tmp_path / "w.bag", turtle_messages(0.4)).read_bytes()
    cut.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(BagFormatError, match=r"cut\.bag: not a readable ROS 1 bag: "):
        Ros1Bag(cut)


def test_rosbag2_sqlite_dir_uses_recorded_definitions(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(1.0))
    with Rosbag2(bag, ros_distro="humble") as rec:
        assert rec.format == "rosbag2-sqlite"
        assert rec.channels[CMD].schema_encoding == "ros2msg"
        got = list(rec.iter_messages([POSE]))
    assert len(got) == 50
    assert get_field(got[3].decode(), "x") == pytest.approx(1.03)


def test_rosbag2_without_definitions_falls_back_to_the_typestore(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(1.0), definitions=False)
    with Rosbag2(bag, ros_distro="humble") as rec:
        cmds = [m.decode() for m in rec.iter_messages([CMD])]  # Twist: in humble
        assert [c.angular.z for c in cmds][:3] == [-0.5, 0.0, 0.5]
        assert rec.decoded_with == {
            CMD: "geometry_msgs/msg/Twist of the ROS 2 humble typestore "
            "(the recording carries no message definition)"
        }
        poses = list(rec.iter_messages([POSE]))
        with pytest.raises(
            EncodingError,
            match=r"topic /turtle1/pose: type turtlesim/msg/Pose: the recording carries no "
            r"message definition and the ROS 2 humble typestore does not know it "
            r"\(try another ros_distro\)",
        ):
            poses[0].decode()


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_typestore_types_decode_by_name_in_every_storage(tmp_path: Path, storage: str) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(1.0), storage=storage)
    with Rosbag2(bag, ros_distro="humble", typestore_types=["geometry_msgs/Twist"]) as rec:
        assert rec.decoded_with == {}
        cmds = [m.decode() for m in rec.iter_messages([CMD, POSE]) if m.topic == CMD]
        assert [c.angular.z for c in cmds][:3] == [-0.5, 0.0, 0.5]
        assert list(rec.decoded_with) == [CMD]  # the pose keeps the bag's definition
        assert "typestore_types names it" in rec.decoded_with[CMD]


def test_ros1_bag_decodes_with_its_own_definitions_only(tmp_path: Path) -> None:
    path = write_ros1(tmp_path / "t.bag", turtle_messages(0.2))
    with Ros1Bag(path) as bag:
        assert [m.decode() for m in bag.iter_messages([POSE])] and bag.decoded_with == {}


def test_unknown_ros_distro_is_an_error(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(0.2))
    with pytest.raises(SourceError, match=r"ros_distro: unknown ROS 2 distribution 'hardy'"):
        Rosbag2(bag, ros_distro="hardy")


def test_ros_distro_from_the_bag_metadata_wins(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(0.2), definitions=False)
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace("ros_distro: rosbags", "ros_distro: foxy"))
    with Rosbag2(bag, ros_distro="jazzy") as rec:
        assert rec.distro == "foxy"
    meta.write_text(meta.read_text().replace("ros_distro: foxy", "ros_distro: rosbags"))
    with Rosbag2(bag, ros_distro="jazzy") as rec:
        assert rec.distro == "jazzy"  # "rosbags" names no distribution


def test_lone_db3_and_mcap_storage(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(0.4))
    db3 = next(bag.glob("*.db3"))
    with Rosbag2(db3, ros_distro="humble") as rec:
        assert rec.format == "rosbag2-sqlite" and rec.channels[POSE].message_count == 20
    mbag = write_rosbag2(tmp_path / "m", turtle_messages(0.4), storage="mcap")
    with Rosbag2(mbag, ros_distro="humble") as rec:
        assert rec.format == "rosbag2-mcap"
        assert [get_field(m.decode(), "x") for m in rec.iter_messages([POSE])][:2] == [
            pytest.approx(1.0),
            pytest.approx(1.01),
        ]


def test_split_bag_is_one_recording_read_in_order(tmp_path: Path) -> None:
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
    with Rosbag2(split, ros_distro="humble") as rec:
        assert rec.channels[POSE].message_count == 100
        times = [m.log_time for m in rec.iter_messages([POSE, CMD])]
    assert times == [m.log_time for m in msgs]


def test_wal_mode_db3_is_never_modified(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(1.0))
    set_wal(next(bag.glob("*.db3")))
    before = _listing(bag)
    for path in (bag, next(bag.glob("*.db3"))):
        with Rosbag2(path, ros_distro="humble") as rec:
            assert sum(1 for m in rec.iter_messages([POSE, CMD]) if m.decode() is not None) == 55
            assert _listing(bag) == before  # no -wal / -shm while open
    assert _listing(bag) == before


def _bag_with_metadata(tmp_path: Path, edit: str, new: str) -> Path:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(0.2))
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    assert edit in text
    meta.write_text(text.replace(edit, new))
    return bag


@pytest.mark.parametrize(
    ("edit", "new", "match"),
    [
        ("storage_identifier: sqlite3", "storage_identifier: parquet", r"unsupported storage"),
        ("- b.db3", "- missing.db3", r"relative_file_paths: missing\.db3 does not exist"),
        ("rosbag2_bagfile_information:", "other:", r"rosbag2_bagfile_information: missing"),
        ("compression_mode: ''", "compression_mode: SOLID", r"compression_mode: unknown mode"),
        (
            "compression_mode: ''",
            "compression_mode: MESSAGE",
            r"compression_format: unsupported format '' \(supported: zstd\)",
        ),
        ("rosbag2_bagfile_information:", "rosbag2_bagfile_information: [: ", r"not valid YAML"),
    ],
)
def test_bad_metadata_yaml_names_the_key(tmp_path: Path, edit: str, new: str, match: str) -> None:
    bag = _bag_with_metadata(tmp_path, edit, new)
    with pytest.raises(BagFormatError, match=rf"metadata\.yaml: .*{match}"):
        Rosbag2(bag, ros_distro="humble")


def test_read_bag_metadata(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(0.2))
    meta = read_bag_metadata(bag / "metadata.yaml")
    assert meta == {
        "storage": "sqlite3",
        "files": ["b.db3"],
        "ros_distro": "rosbags",
        "compression": None,
    }


def test_not_a_db3_and_not_a_bag(tmp_path: Path) -> None:
    junk = tmp_path / "x.db3"
    junk.write_bytes(b"SQLite format 3\x00" + bytes(200))
    with pytest.raises(BagFormatError, match=r"x\.db3: "):
        Rosbag2(junk, ros_distro="humble")
    other = tmp_path / "y.bag"
    other.write_bytes(b"#ROSBAG V2.0\n" + b"\x01" * 50)
    with pytest.raises(BagFormatError, match=r"y\.bag: not a readable ROS 1 bag"):
        Ros1Bag(other)


def test_joint_state_bag(tmp_path: Path) -> None:
    msgs = [
        RosMsg("/joints", T0 + k, "sensor_msgs/msg/JointState", {"wrist": 0.1 * k, "elbow": -1.0})
        for k in range(3)
    ]
    bag = write_rosbag2(tmp_path / "j", msgs)
    with Rosbag2(bag, ros_distro="humble") as rec:
        js = [m.decode() for m in rec.iter_messages(["/joints"])]
    assert list(js[2].name) == ["wrist", "elbow"]
    np.testing.assert_allclose(js[2].position, [0.2, -1.0])


# --- the corpus's traps ---------------------------------------------------------
@pytest.mark.parametrize("folder", ["ros2-db3-rosbag2-talker", "ros2-mcap-rosbag2-talker"])
def test_metadata_qos_mismatch_still_reads_every_message(corpus: Path, folder: str) -> None:
    # metadata.yaml's QoS differs from the storage's: a reader matching on it yields nothing
    with Rosbag2(corpus / folder, ros_distro="humble") as rec:
        data = [m.decode().data for m in rec.iter_messages(["/topic"])]
        assert len(data) == 10 and rec.channels["/topic"].message_count == 10
    assert all(isinstance(d, str) and d for d in data)


def test_corpus_db3_read_leaves_the_directory_unchanged(corpus: Path) -> None:
    bag = corpus / "ros2-db3-evo-tf"
    before = _listing(bag)
    with Rosbag2(bag, ros_distro="humble") as rec:
        assert sum(1 for m in rec.iter_messages(["/tf"]) if m.decode() is not None) == 517
    assert _listing(bag) == before


def test_db3_stored_out_of_order_reads_sorted_or_as_stored(tmp_path: Path) -> None:
    msgs = turtle_messages(1.0)
    runs = msgs + [RosMsg(m.topic, m.log_time - 10**9, m.msgtype, m.values) for m in msgs]
    bag = write_rosbag2(tmp_path / "b", runs)  # the second run logged with earlier times
    with Rosbag2(bag, ros_distro="humble") as rec:
        by_time = [m.log_time for m in rec.iter_messages([POSE, CMD])]
        as_stored = [m.log_time for m in rec.iter_messages([POSE, CMD], order="file")]
    assert by_time == sorted(m.log_time for m in runs)
    assert as_stored == [m.log_time for m in runs]


def test_rosbag2_big_endian_header_is_noted_and_cdr_little_endian_overrides_it(
    tmp_path: Path,
) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(1.0))
    set_cdr_header(next(bag.glob("*.db3")), CMD, bytes(4))  # big-endian over little-endian
    with Rosbag2(bag, ros_distro="humble") as rec:
        first = next(iter(rec.iter_messages([CMD]))).decode()
        assert first.angular.z != -0.5  # read big-endian, as the header says
        assert rec.cdr_big_endian == {CMD: "CDR_BE header: decoded big-endian"}
    with Rosbag2(bag, ros_distro="humble", cdr_little_endian=[CMD]) as rec:
        cmds = [m.decode() for m in rec.iter_messages([CMD, POSE]) if m.topic == CMD]
        assert [c.angular.z for c in cmds][:3] == [-0.5, 0.0, 0.5]
        assert rec.cdr_big_endian == {
            CMD: "CDR_BE header: decoded little-endian (cdr_little_endian)"
        }  # the pose's header is little-endian: not noted


def test_ros1_bag_has_no_cdr_header(tmp_path: Path) -> None:
    path = write_ros1(tmp_path / "t.bag", turtle_messages(0.2))
    with Ros1Bag(path) as bag:
        assert [m.decode() for m in bag.iter_messages([POSE])] and bag.cdr_big_endian == {}


@pytest.mark.parametrize(
    "rel",
    [
        "ros1-bag-tilt-laser/tilt_laser.bag",  # 2 uncompressed chunks, custom types
        "ros1-bag-evo-tf/tf_example.bag",  # lz4
        "ros1-bag-inorbit-sensors/fake_sensors_sample.bag",
    ],
)
def test_corpus_ros1_bags_read_the_same_by_scanning(corpus: Path, tmp_path: Path, rel: str) -> None:
    with Ros1Bag(corpus / rel) as bag:
        topics = sorted(bag.channels)
        want = [(m.topic, m.log_time, m.data) for m in bag.iter_messages(topics)]
        stored = [(m.topic, m.log_time) for m in bag.iter_messages(topics, order="file")]
        channels = bag.channels
    copy = tmp_path / "damaged.bag"
    shutil.copy(corpus / rel, copy)
    _patch_first(copy, b"\x0a\x00\x00\x00count=", 123456)  # an index that does not add up
    with Ros1Bag(copy) as bag:
        assert bag.reader_warnings and bag.channels == channels
        assert [(m.topic, m.log_time, m.data) for m in bag.iter_messages(topics)] == want
    assert sorted(stored) == sorted((t, s) for t, s, _ in want)


def test_damage_inside_a_ros1_chunk_is_found_while_reading(tmp_path: Path) -> None:
    """A bag whose index is intact opens; a message record damaged in the middle (its
    first header field declares 10**6 bytes) ends the reading with one line, after the
    messages before it (the branch the fuzz test's random bytes rarely reach)."""
    data = bytearray(write_ros1(tmp_path / "w.bag", turtle_messages(1.0)).read_bytes())
    records = [i for i in range(len(data)) if data[i : i + 4] == b"op=\x02"]
    assert len(records) == 55
    at = records[27] - 4  # the field's length, just before "op=\x02"
    data[at : at + 4] = (10**6).to_bytes(4, "little")
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    seen = 0
    with (
        Ros1Bag(bad) as rec,
        pytest.raises(
            BagFormatError, match=r"bad\.bag: corrupt ROS 1 bag: ReaderError: Declared field"
        ) as caught,
    ):
        for _ in rec.iter_messages(list(rec.channels)):
            seen += 1
    assert 0 < seen < 55 and "\n" not in str(caught.value)


def test_damage_inside_a_db3_row_is_found_while_reading(tmp_path: Path) -> None:
    """The per-topic counts read at opening never decode a message's data; a row whose
    blob declares more bytes than it holds is found when it is read, in one line."""
    import sqlite3

    bag = write_rosbag2(tmp_path / "b2", turtle_messages(1.0))
    db = next(bag.glob("*.db3"))
    with sqlite3.connect(db) as con:
        rows = con.execute("SELECT data FROM messages ORDER BY id").fetchall()
    con.close()
    blob = bytes(rows[len(rows) // 2][0])
    raw = bytearray(db.read_bytes())
    at = raw.index(blob) - 9  # the record header's serial type of the data column
    assert (raw.count(blob), raw[at]) == (1, 12 + 2 * len(blob))  # one blob of 24 bytes
    raw[at] += 2 * 21  # declares 45 bytes
    db.write_bytes(bytes(raw))
    seen = 0
    with (
        Rosbag2(bag, ros_distro="humble") as rec,
        pytest.raises(
            BagFormatError,
            match=r"b2\.db3: corrupt rosbag2 sqlite3 file: DatabaseError: database disk image",
        ) as caught,
    ):
        for _ in rec.iter_messages(list(rec.channels)):
            seen += 1
    assert 0 < seen < len(rows) and "\n" not in str(caught.value)
