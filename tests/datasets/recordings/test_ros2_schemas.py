"""Tests of dockrl.datasets.recordings.ros2_schemas: where a ROS 2 topic's definition comes from."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest

from dockrl.datasets.recordings.model import SourceMessage
from dockrl.datasets.recordings.ros2_schemas import (
    CDR_KINDS,
    Ros2Definitions,
    as_little_endian,
    cdr_kind,
    is_big_endian,
    is_service_event,
    ros2_typestore,
    service_event_store,
    valid_type_name,
)
from dockrl.errors import EncodingError, McapFormatError, SourceError

W = "rec.mcap: topic /t"
SEP = "=" * 80


class _Cdr:
    """A little-endian CDR writer (alignment from the end of the 4-byte header)."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def put(self, fmt: str, *values: Any) -> _Cdr:
        size = struct.calcsize("<" + fmt.lstrip("0123456789")[0])
        self.buf += b"\x00" * (-len(self.buf) % size)
        self.buf += struct.pack("<" + fmt, *values)
        return self

    def text(self, value: str) -> _Cdr:
        raw = value.encode() + b"\x00"
        return self.put("I", len(raw)).put(f"{len(raw)}s", raw)

    def bytes(self) -> bytes:
        return b"\x00\x01\x00\x00" + bytes(self.buf)


def _event_info(cdr: _Cdr, event_type: int, seq: int) -> _Cdr:
    cdr.put("B", event_type).put("i", 1700000000).put("I", 5)
    return cdr.put("16B", *range(16)).put("q", seq)


def _log(level: int = 20) -> bytes:
    store = ros2_typestore("humble")
    Time = store.types["builtin_interfaces/msg/Time"]
    log = store.types["rcl_interfaces/msg/Log"](
        Time(1, 2), level, "node", "hello", "f.cpp", "fn", 38
    )
    return bytes(store.serialize_cdr(log, "rcl_interfaces/msg/Log"))


def test_type_names() -> None:
    assert valid_type_name("std_msgs/msg/String") and valid_type_name("std_msgs/String")
    assert not valid_type_name("String") and not valid_type_name("a/srv/X")
    assert is_service_event("example_interfaces/srv/AddTwoInts_Event")
    assert not is_service_event("example_interfaces/srv/AddTwoInts_Request")
    assert not is_service_event("pkg/msg/Some_Event")


def test_unknown_distro_is_an_error() -> None:
    with pytest.raises(SourceError, match=r"ros_distro: unknown ROS 2 distribution 'hardy'"):
        Ros2Definitions("hardy")


def test_no_definition_decodes_with_the_typestore_and_notes_it() -> None:
    defs = Ros2Definitions("humble")
    dec = defs.decoder(W, "/t", "rcl_interfaces/msg/Log", "cdr", "msg", "")
    assert dec(_log(30)).level == 30
    assert defs.notes == {
        "/t": "rcl_interfaces/msg/Log of the ROS 2 humble typestore "
        "(the recording carries no message definition)"
    }


def test_no_definition_of_an_unknown_type_names_topic_type_and_distro() -> None:
    defs = Ros2Definitions("jazzy")
    with pytest.raises(
        EncodingError,
        match=r"^rec\.mcap: topic /t: type my_msgs/msg/X: the recording carries no message "
        r"definition and the ROS 2 jazzy typestore does not know it \(try another ros_distro\)",
    ):
        defs.decoder(W, "/t", "my_msgs/X", "cdr", "msg", " \n")
    assert defs.notes == {}


def test_a_typestore_mismatch_names_the_distro_and_ros_distro() -> None:
    # SolidPrimitive gained `polygon` after Foxy: a Foxy message is too short for Humble's layout
    foxy = ros2_typestore("foxy")
    cls = foxy.types["shape_msgs/msg/SolidPrimitive"]
    dims = np.array([1.0, 2.0, 3.0])
    data = bytes(foxy.serialize_cdr(cls(1, dims), "shape_msgs/msg/SolidPrimitive"))
    humble = Ros2Definitions("humble").decoder(
        W, "/t", "shape_msgs/msg/SolidPrimitive", "cdr", "msg", ""
    )
    msg = SourceMessage("rec.mcap", "/t", 7, data, humble)
    with pytest.raises(
        McapFormatError,
        match=r"^rec\.mcap: topic /t: cannot decode the message at log_time 7: SerdeError: the "
        r"ROS 2 humble typestore's definition does not fit \(a recording from another "
        r"distribution needs its ros_distro\): Could not deserialize",
    ):
        msg.decode()
    right = Ros2Definitions("foxy").decoder(
        W, "/t", "shape_msgs/msg/SolidPrimitive", "cdr", "msg", ""
    )
    assert list(right(data).dimensions) == [1.0, 2.0, 3.0]


def test_a_wrong_recorded_definition_points_to_typestore_types() -> None:
    stub = "uint8 level"  # what the rosbag2 talker test bag stores for Log
    dec = Ros2Definitions().decoder(W, "/t", "rcl_interfaces/msg/Log", "cdr", "msg", stub)
    with pytest.raises(
        Exception,
        match=r"^the recording's own definition does not fit \(if it is wrong, typestore_types "
        r"can name the type .*\): CDR message size mismatch",
    ):
        dec(_log())
    defs = Ros2Definitions("humble", ["rcl_interfaces/Log"])  # the short name works too
    log = defs.decoder(W, "/t", "rcl_interfaces/msg/Log", "cdr", "msg", stub)(_log(40))
    assert (log.level, log.msg, log.line) == (40, "hello", 38)
    assert "typestore_types names it" in defs.notes["/t"]


def test_typestore_types_of_an_unknown_type_is_an_error() -> None:
    defs = Ros2Definitions("humble", ["my_msgs/msg/X"])
    with pytest.raises(
        EncodingError,
        match=r"type my_msgs/msg/X: typestore_types names it; .* and the ROS 2 humble "
        r"typestore does not know it",
    ):
        defs.override(W, "/t", "my_msgs/msg/X", "int32 a")


def test_the_recorded_definition_is_used_otherwise() -> None:
    defs = Ros2Definitions()
    assert defs.override(W, "/t", "std_msgs/msg/String", "string data") is None
    dec = defs.decoder(W, "/t", "std_msgs/msg/String", "cdr", "msg", "string data")
    assert dec(_Cdr().text("hi").bytes()).data == "hi"
    assert defs.notes == {}  # the recording's own definition is not noted
    with pytest.raises(EncodingError, match=r"serialization format 'ros1'"):
        defs.decoder(W, "/t", "std_msgs/msg/String", "ros1", "msg", "string data")


PROBE = (
    f"{SEP}\nSRV: demo_srvs/srv/Probe\ngeometry_msgs/Point p\n---\nbool ok\nstring text\n\n"
    f"{SEP}\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
)


def test_service_event_is_rebuilt_from_the_srv_text() -> None:
    defs = Ros2Definitions("humble")  # no service_msgs in humble: Iron's ServiceEventInfo
    dec = defs.override(W, "/probe/_service_event", "demo_srvs/srv/Probe_Event", PROBE)
    assert dec is not None
    req = _event_info(_Cdr(), 0, 7).put("I", 1).put("3d", 1.5, -2.0, 3.25).put("I", 0)
    got = dec(req.bytes())
    assert (got.info.event_type, got.info.sequence_number, got.info.stamp.sec) == (0, 7, 1700e6)
    assert list(got.info.client_gid) == list(range(16))
    assert [(p.p.x, p.p.y, p.p.z) for p in got.request] == [(1.5, -2.0, 3.25)]
    assert list(got.response) == []
    resp = _event_info(_Cdr(), 2, 7).put("I", 0).put("I", 1).put("B", 1).text("fine")
    got = dec(resp.bytes())
    assert list(got.request) == [] and [(r.ok, r.text) for r in got.response] == [(True, "fine")]
    assert defs.notes["/probe/_service_event"] == (
        "demo_srvs/srv/Probe_Event rebuilt from the recording's .srv text and "
        "service_msgs/msg/ServiceEventInfo of the ROS 2 iron typestore"
    )


def test_service_event_with_an_empty_request() -> None:
    store, distro = service_event_store(
        W, "std_srvs/srv/Trigger_Event", "---\nbool success\nstring message\n", "jazzy"
    )
    assert distro == "jazzy"
    # an empty ROS 2 struct is serialized as one uint8
    data = _event_info(_Cdr(), 1, 3).put("I", 1).put("B", 0).put("I", 0).bytes()
    got = store.deserialize_cdr(data, "std_srvs/srv/Trigger_Event")
    assert len(got.request) == 1 and list(got.response) == []


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("int64 a\nint64 b\n", r"not a \.srv text \(expected one '---' line .* found 0\)"),
        ("int64 a\n---\nint64 b\n---\nint64 c\n", r"found 2\)"),
        (f"int64 a\n---\nint64 b\n{SEP}\nIDL: x/msg/Y\nmodule x {{}};\n", r"'IDL: x/msg/Y'"),
        ("int64 a\n---\nnot_a_pkg/ bad [\n", r"cannot rebuild the service event"),
        ("my_msgs/Missing a\n---\nint64 b\n", r"cannot rebuild the service event"),
    ],
)
def test_a_bad_service_definition_is_one_clear_error(text: str, match: str) -> None:
    with pytest.raises(
        EncodingError, match=rf"^rec\.mcap: topic /t: type p/srv/S_Event: .*{match}"
    ):
        Ros2Definitions().override(W, "/t", "p/srv/S_Event", text)


# --- byte order -------------------------------------------------------------------
LE_3_3 = struct.pack("<d", 3.3)  # a std_msgs/Float64 payload, little-endian


def test_every_big_endian_kind_rewrites_to_its_little_endian_twin() -> None:
    for rid, name in CDR_KINDS.items():
        data = rid.to_bytes(2, "big") + bytes(2) + LE_3_3
        assert cdr_kind(data) == name and is_big_endian(data) == name.endswith("_BE")
        out = as_little_endian(data)
        twin = rid + 1 if name.endswith("_BE") else rid
        assert out == twin.to_bytes(2, "big") + bytes(2) + LE_3_3
        assert CDR_KINDS[twin] == name.replace("_BE", "_LE")
    for odd in (b"", b"\x00", b"\x12\x34rest", b"{}"):  # short, unknown ids: untouched
        assert as_little_endian(odd) is odd and not is_big_endian(odd)


def _float64(defs: Ros2Definitions) -> Any:
    return defs.decoder(W, "/t", "std_msgs/msg/Float64", "cdr", "msg", "float64 data\n")


def test_a_big_endian_header_is_noted_and_decoded_as_it_says() -> None:
    defs = Ros2Definitions()
    plain = _float64(defs)
    first = bytes(4) + LE_3_3
    decoder = defs.byte_order("/t", first, plain)
    assert decoder is plain  # nothing added to the per-message path
    assert defs.big_endian == {"/t": "CDR_BE header: decoded big-endian"}
    assert decoder(first).data == struct.unpack(">d", LE_3_3)[0]  # the garbage it says
    little = Ros2Definitions()
    assert little.byte_order("/t", b"\x00\x01\x00\x00" + LE_3_3, plain) is plain
    assert little.big_endian == {}


def test_cdr_little_endian_decodes_every_big_endian_message_little_endian() -> None:
    defs = Ros2Definitions(cdr_little_endian=["/t"])
    decoder = defs.byte_order("/t", bytes(4) + LE_3_3, _float64(defs))
    assert defs.big_endian == {"/t": "CDR_BE header: decoded little-endian (cdr_little_endian)"}
    assert decoder(bytes(4) + LE_3_3).data == pytest.approx(3.3)
    assert decoder(b"\x00\x01\x00\x00" + LE_3_3).data == pytest.approx(3.3)  # LE: as is
    assert defs.byte_order("/u", bytes(4) + LE_3_3, _float64(defs)) is not decoder
    assert set(defs.big_endian) == {"/t", "/u"}  # /u is not listed: decoded as it says
    assert "decoded big-endian" in defs.big_endian["/u"]
    # a listed topic whose first header is little-endian: not noted, later ones still fixed
    late = Ros2Definitions(cdr_little_endian=["/t"])
    dec = late.byte_order("/t", b"\x00\x01\x00\x00" + LE_3_3, _float64(late))
    assert late.big_endian == {} and dec(bytes(4) + LE_3_3).data == pytest.approx(3.3)
