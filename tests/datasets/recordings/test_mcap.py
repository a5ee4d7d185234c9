"""Tests of dockrl.datasets.recordings.mcap: reading, decoding, images, bad files, fuzz."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dockrl.datasets.recordings.mcap import McapSource, SourceMessage
from dockrl.datasets.recordings.messages import decode_image, get_field
from dockrl.errors import DockrlError, EncodingError, McapFormatError, TopicMapError
from tests.mcap_builders import (
    STATE_NAMES,
    TOPICS,
    WRITERS,
    Msg,
    docking_messages,
    frame_image,
    write_float64,
    write_json,
    write_ros2,
)


def _messages(src: McapSource, topic: str) -> list[SourceMessage]:
    return list(src.iter_messages([topic]))


@pytest.mark.parametrize("flavor", sorted(WRITERS))
def test_channels_and_messages_in_file_order(tmp_path: Path, flavor: str) -> None:
    path = WRITERS[flavor](tmp_path / "r.mcap", docking_messages(4))
    with McapSource(path) as src:
        assert set(src.channels) == {TOPICS[k] for k in ("image", "state", "action", "docked")}
        assert src.channels[TOPICS["state"]].message_count == 4
        enc = src.channels[TOPICS["action"]].message_encoding
        assert enc == {"ros2": "cdr", "protobuf": "protobuf", "json": "json"}[flavor]
        msgs = list(src.iter_messages([TOPICS["state"], TOPICS["action"]]))
    assert [m.topic for m in msgs[:2]] == [TOPICS["state"], TOPICS["action"]]
    times = [m.log_time for m in msgs]
    assert times == sorted(times) and len(msgs) == 8
    field = "x" if flavor == "protobuf" else "d"
    assert get_field(msgs[2].decode(), field) == pytest.approx(90.0)
    action_field = "value" if flavor == "protobuf" else "data"
    assert get_field(msgs[3].decode(), action_field) == "B"


@pytest.mark.parametrize("flavor", sorted(WRITERS))
@pytest.mark.parametrize("kind", ["image", "bgr8", "mono8", "png", "jpeg"])
def test_decode_image_every_encoding(tmp_path: Path, flavor: str, kind: str) -> None:
    path = WRITERS[flavor](tmp_path / "r.mcap", docking_messages(3, image_kind=kind))
    with McapSource(path) as src:
        img = decode_image(_messages(src, TOPICS["image"])[2])
    want = frame_image(2)
    if kind == "mono8":
        want = np.repeat(want[..., :1], 3, axis=2)
    assert img.dtype == np.uint8 and img.shape == (16, 24, 3)
    tol = 12 if kind == "jpeg" else 0
    assert np.abs(img.astype(int) - want.astype(int)).max() <= tol


def test_decoded_message_is_cached(tmp_path: Path) -> None:
    path = write_ros2(tmp_path / "r.mcap", docking_messages(1))
    with McapSource(path) as src:
        msg = _messages(src, TOPICS["state"])[0]
        assert msg.decode() is msg.decode()


def test_get_field_dotted_paths() -> None:
    assert get_field({"a": {"b": {"c": 3}}}, "a.b.c") == 3
    with pytest.raises(LookupError, match="b"):
        get_field({"a": {}}, "a.b")


# --- bad files ----------------------------------------------------------------
def test_empty_file(tmp_path: Path) -> None:
    (tmp_path / "e.mcap").write_bytes(b"")
    with pytest.raises(McapFormatError, match=r"e\.mcap: empty file"):
        McapSource(tmp_path / "e.mcap")


def test_not_an_mcap_file(tmp_path: Path) -> None:
    (tmp_path / "t.mcap").write_text("just some text, not a recording\n")
    with pytest.raises(McapFormatError, match=r"t\.mcap: not an MCAP file"):
        McapSource(tmp_path / "t.mcap")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(McapFormatError, match=r"gone\.mcap: cannot open"):
        McapSource(tmp_path / "gone.mcap")


def test_truncated_file(tmp_path: Path) -> None:
    path = write_ros2(tmp_path / "r.mcap", docking_messages(5))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(McapFormatError, match=r"r\.mcap: truncated MCAP file"):
        McapSource(path)


def test_corrupt_chunk_is_a_format_error(tmp_path: Path) -> None:
    path = write_ros2(tmp_path / "r.mcap", docking_messages(5))
    data = bytearray(path.read_bytes())
    mid = len(data) // 3
    data[mid : mid + 64] = bytes(64)
    path.write_bytes(bytes(data))
    with pytest.raises(McapFormatError, match=r"r\.mcap: corrupt MCAP"):
        _read_everything(path)


def _json_with_encoding(path: Path, message_encoding: str) -> Path:
    msgs = [Msg(TOPICS["state"], 1, "state", dict.fromkeys(STATE_NAMES, 1.0))]
    return write_json(path, msgs, message_encoding=message_encoding)


def test_unknown_message_encoding(tmp_path: Path) -> None:
    path = _json_with_encoding(tmp_path / "u.mcap", "msgpack")
    with (
        McapSource(path) as src,
        pytest.raises(
            EncodingError,
            match=r"u\.mcap: topic /perception/state: unknown message encoding 'msgpack'",
        ),
    ):
        msgs = list(src.iter_messages([TOPICS["state"]]))  # listing decodes nothing
        msgs[0].decode()


def test_unparsable_schema(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    from mcap.writer import Writer

    path = tmp_path / "s.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema("bad_msgs/msg/X", "ros2msg", b"not a [ valid } msgdef ###")
        cid = w.register_channel("/x", "cdr", sid)
        w.add_message(cid, log_time=1, data=b"\x00\x01\x00\x00", publish_time=1)
        w.finish()
    with (
        McapSource(path) as src,
        pytest.raises(
            EncodingError, match=r"s\.mcap: topic /x: cannot use schema 'bad_msgs/msg/X'"
        ),
    ):
        msgs = list(src.iter_messages(["/x"]))  # listing decodes nothing
        msgs[0].decode()
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # the parser's own prints are swallowed


def _one_channel(path: Path, schema: str, text: bytes, payloads: list[bytes]) -> Path:
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        cid = w.register_channel("/x", "cdr", w.register_schema(schema, "ros2msg", text))
        for i, data in enumerate(payloads):
            w.add_message(cid, log_time=i + 1, data=data, publish_time=i + 1)
        w.finish()
    return path


def _string_cdr(text: str) -> bytes:
    raw = text.encode() + b"\x00"
    return b"\x00\x01\x00\x00" + len(raw).to_bytes(4, "little") + raw


def test_empty_ros2_schema_decodes_with_the_ros_distro_typestore(tmp_path: Path) -> None:
    path = _one_channel(tmp_path / "e.mcap", "std_msgs/String", b"", [_string_cdr("hi")])
    with McapSource(path, ros_distro="jazzy") as src:
        assert src.decoded_with == {}  # nothing decoded yet
        assert _messages(src, "/x")[0].decode().data == "hi"
        assert src.decoded_with == {
            "/x": "std_msgs/msg/String of the ROS 2 jazzy typestore "
            "(the recording carries no message definition)"
        }


def test_empty_ros2_schema_of_an_unknown_type_names_topic_type_distro(tmp_path: Path) -> None:
    path = _one_channel(tmp_path / "u.mcap", "my_msgs/msg/Thing", b"  \n", [_string_cdr("a")])
    with (
        McapSource(path) as src,
        pytest.raises(
            EncodingError,
            match=r"u\.mcap: topic /x: type my_msgs/msg/Thing: the recording carries no message "
            r"definition and the ROS 2 humble typestore does not know it",
        ),
    ):
        _messages(src, "/x")[0].decode()


def test_typestore_types_wins_over_the_schema(tmp_path: Path) -> None:
    # a schema whose text does not fit the data: decoded by name instead
    path = _one_channel(tmp_path / "t.mcap", "std_msgs/msg/String", b"int8 x", [_string_cdr("ok")])
    with McapSource(path, typestore_types=["std_msgs/msg/String"]) as src:
        assert _messages(src, "/x")[0].decode().data == "ok"
        assert "typestore_types names it" in src.decoded_with["/x"]


def test_service_event_channel_decodes_as_the_rebuilt_event(tmp_path: Path) -> None:
    info = bytes([1, 0, 0, 0]) + (5).to_bytes(4, "little") * 2 + bytes(16) + bytes(4)
    info += (9).to_bytes(8, "little")  # sequence_number, 8-aligned
    request = (1).to_bytes(4, "little") + bytes(4) + (2).to_bytes(8, "little") * 2
    data = b"\x00\x01\x00\x00" + info + request + bytes(4)  # no response
    path = _one_channel(
        tmp_path / "s.mcap",
        "example_interfaces/srv/AddTwoInts_Event",
        b"int64 a\nint64 b\n---\nint64 sum\n",
        [data],
    )
    with McapSource(path) as src:
        event = _messages(src, "/x")[0].decode()
        assert (event.info.event_type, event.info.sequence_number) == (1, 9)
        assert [(r.a, r.b) for r in event.request] == [(2, 2)] and list(event.response) == []
        assert "rebuilt from the recording's .srv text" in src.decoded_with["/x"]


def test_corrupt_payload_names_topic(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "p.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("s", "jsonschema", json.dumps({"type": "object"}).encode())
        cid = w.register_channel("/j", "json", sid)
        w.add_message(cid, log_time=5, data=b"{not json", publish_time=5)
        w.finish()
    with McapSource(path) as src:
        msg = _messages(src, "/j")[0]
    with pytest.raises(McapFormatError, match=r"p\.mcap: topic /j: cannot decode the message"):
        msg.decode()


def test_require_topics_names_missing_topic(tmp_path: Path) -> None:
    path = write_ros2(tmp_path / "r.mcap", docking_messages(2, camera=None))
    with (
        McapSource(path) as src,
        pytest.raises(
            TopicMapError, match=r"r\.mcap: topic /camera/head/image_raw: mapped .* not in the rec"
        ),
    ):
        src.require_topics([TOPICS["state"], TOPICS["image"]])


def test_bad_images_are_encoding_errors(tmp_path: Path) -> None:
    msgs = [
        Msg("/a", 1, "float", 1.0),  # not an image at all
        Msg("/b", 2, "image", frame_image(0)),
    ]
    path = write_json(tmp_path / "i.mcap", msgs)
    with McapSource(path) as src:
        not_image, image = list(src.iter_messages(["/a", "/b"]))
    with pytest.raises(EncodingError, match=r"i\.mcap: topic /a: log_time 1: not an image"):
        decode_image(not_image)
    decoded = image.decode()
    decoded["encoding"] = "yuv422"
    with pytest.raises(EncodingError, match=r"topic /b: .*image encoding 'yuv422'"):
        decode_image(image)
    decoded["encoding"] = "rgb8"
    decoded["data"] = decoded["data"][:40]
    with pytest.raises(EncodingError, match=r"topic /b: .*needs 1152 bytes"):
        decode_image(image)
    decoded.clear()
    decoded.update(format="jpeg", data="AAAA")
    with pytest.raises(EncodingError, match=r"topic /b: .*cannot decode the jpeg image"):
        decode_image(image)
    decoded.update(format="webm")
    with pytest.raises(EncodingError, match=r"compressed image format 'webm'"):
        decode_image(image)


# --- fuzz -----------------------------------------------------------------------
_FUZZ_SEED: dict[bool, bytes] = {}


def _seed_bytes(tmp: Path, plain: bool) -> bytes:
    """A small recording; ``plain``: no compression and no CRCs, so flips reach the decoders."""
    if plain not in _FUZZ_SEED:
        from mcap.writer import CompressionType

        kw = {"compression": CompressionType.NONE, "enable_crcs": False} if plain else {}
        msgs = docking_messages(6, camera=(4, 6))
        path = write_ros2(tmp / "seed.mcap", msgs, chunk_size=2048, **kw)
        _FUZZ_SEED[plain] = path.read_bytes()
    return _FUZZ_SEED[plain]


def _read_everything(path: Path, phase: list[str] | None = None) -> None:
    """Open, iterate and decode every message; ``phase[0]`` says where it was (``open``,
    ``messages``: the next message of the iterator, ``decode``) when it raised."""
    where = phase if phase is not None else ["open"]
    where[0] = "open"
    with McapSource(path) as src:
        where[0] = "messages"
        for msg in src.iter_messages(src.channels):
            where[0] = "decode"
            msg.decode()
            if msg.topic == TOPICS["image"]:
                decode_image(msg)
            where[0] = "messages"


corruption = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0), st.integers(0, 255)),
    st.tuples(st.just("flip"), st.floats(0.0, 1.0), st.integers(1, 255)),
    st.tuples(st.just("splice"), st.floats(0.0, 1.0), st.floats(0.0, 1.0)),
)


def test_fuzz_corrupted_bytes_raise_only_dockrl_errors(tmp_path: Path) -> None:
    """Every corruption reads fine or raises one DockrlError line naming the file; the
    error branch is reached both when the file is opened (magic, summary) and while its
    messages are read (chunks, CRCs, records): counted per phase, so a reader that let
    damage past its header checks fails the count."""
    reached = {"open": 0, "messages": 0, "decode": 0, "read": 0}

    @settings(max_examples=100, deadline=None, derandomize=True)
    @given(plain=st.booleans(), ops=st.lists(corruption, min_size=1, max_size=3))
    def one(plain: bool, ops: list[tuple[str, float, float]]) -> None:
        data = bytearray(_seed_bytes(tmp_path, plain))
        for op, a, b in ops:
            pos = int(a * (len(data) - 1)) if data else 0
            if op == "truncate":
                data = data[:pos]
            elif op == "flip" and data:
                data[pos] ^= int(b)
            elif op == "splice" and data:  # copy a block of the file over another place
                src = int(float(b) * (len(data) - 1))
                block = data[src : src + 512]
                data[pos : pos + len(block)] = block
        path = tmp_path / "fuzz.mcap"
        path.write_bytes(bytes(data))
        phase = ["open"]
        try:
            _read_everything(path, phase)
        except DockrlError as err:
            assert str(err).startswith(str(path)), err
            assert "\n" not in str(err)
            reached[phase[0]] += 1
        else:
            reached["read"] += 1

    one()
    # measured (hypothesis 6.177, derandomized): open 70, messages 10, decode 1, read 19;
    # a decode error is too rare in 100 examples to demand
    assert reached["open"] > 0 and reached["messages"] > 0, reached


def test_a_big_endian_cdr_header_is_noted_and_cdr_little_endian_overrides_it(
    tmp_path: Path,
) -> None:
    # PlotJuggler's test files: header 00 00 (CDR_BE) before little-endian float64s
    path = write_float64(tmp_path / "pj.mcap", {"/good": [0.0, 3.3, 6.6], "/other": [1.0]})
    with McapSource(path) as src:
        assert src.cdr_big_endian == {}  # nothing decoded yet
        garbage = [m.decode().data for m in _messages(src, "/good")]
        assert garbage[1] == pytest.approx(1.9035985662481e185)  # what the header says
        assert src.cdr_big_endian == {"/good": "CDR_BE header: decoded big-endian"}
    with McapSource(path, cdr_little_endian=["/good"]) as src:
        assert [m.decode().data for m in _messages(src, "/good")] == pytest.approx([0, 3.3, 6.6])
        assert src.cdr_big_endian == {
            "/good": "CDR_BE header: decoded little-endian (cdr_little_endian)"
        }  # /other is never decoded: not noted
    little = write_float64(tmp_path / "le.mcap", {"/good": [3.3]}, header=b"\x00\x01\x00\x00")
    with McapSource(little, cdr_little_endian=["/good"]) as src:
        assert _messages(src, "/good")[0].decode().data == pytest.approx(3.3)
        assert src.cdr_big_endian == {}


def test_non_cdr_channels_have_no_byte_order_check(tmp_path: Path) -> None:
    path = write_json(tmp_path / "j.mcap", docking_messages(1))
    with McapSource(path, cdr_little_endian=[TOPICS["state"]]) as src:
        assert _messages(src, TOPICS["state"])[0].decode()  # JSON text starts with '{"'
        assert src.cdr_big_endian == {}
