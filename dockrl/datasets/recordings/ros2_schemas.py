"""ROS 2 message definitions: where a topic's definition comes from, and its CDR decoder.

One :class:`Ros2Definitions` per recording decides, per ROS 2 (``cdr``) topic:

1. a type the topic map lists in ``typestore_types``: the rosbags typestore of
   ``ros_distro``, ignoring the recording's own definition (rosbag2 itself
   never uses the stored definitions for playback; some bags hold stubs);
2. a recording that carries no definition (rosbag2 bags before Iron, an MCAP
   schema with empty text): that typestore when it knows the type, else an
   error naming topic, type and distribution;
3. a service-event channel (``pkg/srv/X_Event``, whose definition is the
   ``.srv`` text): the ``_Event`` message rosidl generates from it, rebuilt as
   ``service_msgs/ServiceEventInfo info``, ``X_Request[<=1] request``,
   ``X_Response[<=1] response`` (ServiceEventInfo from the typestore, or
   Iron's, the first distribution with service events, when it predates them);
4. otherwise the recording's definition (:meth:`Ros2Definitions.from_definition`
   with rosbags, or the caller's decoder: mcap-ros2-support for MCAP).

Cases 1-3 are noted per topic in :attr:`Ros2Definitions.notes` (the ingest
report's ``decoded_with``). A message that does not fit a rosbags definition
fails with a hint naming where the definition came from.

Byte order: a CDR message starts with a 2-byte representation id
(:data:`CDR_KINDS`) that says whether its payload is big- or little-endian;
both decoders honour it. :meth:`Ros2Definitions.byte_order` checks a topic's
first decoded message: a big-endian header (rare in ROS 2, and a writer bug
when the payload is really little-endian, e.g. PlotJuggler's test generator)
is noted in :attr:`Ros2Definitions.big_endian` (the ingest report's
``cdr_big_endian``), and the topics of ``cdr_little_endian`` are decoded
little-endian whatever their header says (:func:`as_little_endian`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from functools import cache
from typing import Any

from dockrl.datasets.recordings.model import DEFAULT_ROS_DISTRO, describe
from dockrl.errors import DockrlError, EncodingError, SourceError

#: ROS 2 distributions with a rosbags typestore (``ros_distro``).
ROS2_DISTROS = (
    "dashing",
    "eloquent",
    "foxy",
    "galactic",
    "humble",
    "iron",
    "jazzy",
    "kilted",
    "lyrical",
)
Decoder = Callable[[bytes], Any]
#: The message every service event starts with, and the first distribution that has it.
EVENT_INFO = "service_msgs/msg/ServiceEventInfo"
EVENT_DISTRO = "iron"
_SEPARATOR = re.compile(r"^={3,}[ \t]*$", re.MULTILINE)
_TYPE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/(?:msg/)?[A-Za-z][A-Za-z0-9_]*$")
#: CDR representation ids (a message's first 2 bytes, big-endian) -> name; an even id
#: is big-endian, the next odd one its little-endian twin (DDS-XTypes 7.6.3.1.2).
CDR_KINDS = {
    0x0000: "CDR_BE",
    0x0001: "CDR_LE",
    0x0002: "PL_CDR_BE",
    0x0003: "PL_CDR_LE",
    0x0006: "CDR2_BE",
    0x0007: "CDR2_LE",
    0x0008: "D_CDR2_BE",
    0x0009: "D_CDR2_LE",
    0x000A: "PL_CDR2_BE",
    0x000B: "PL_CDR2_LE",
}
#: The low byte of the big-endian ids (every id's high byte is 0).
_BIG_ENDIAN_LOW = frozenset(rid for rid, name in CDR_KINDS.items() if name.endswith("_BE"))
#: How a topic with a big-endian CDR header was decoded (:attr:`Ros2Definitions.big_endian`).
AS_HEADER_SAYS = "decoded big-endian"
AS_LITTLE_ENDIAN = "decoded little-endian (cdr_little_endian)"


@cache
def ros2_typestore(distro: str) -> Any:
    """The rosbags typestore of a ROS 2 distribution (cached)."""
    from rosbags.typesys import Stores, get_typestore

    check_distro(distro)
    return get_typestore(Stores(f"ros2_{distro}"))


def check_distro(distro: str) -> None:
    """Raise SourceError unless ``distro`` is one of :data:`ROS2_DISTROS`."""
    if distro not in ROS2_DISTROS:
        msg = f"ros_distro: unknown ROS 2 distribution {distro!r} (choose from {ROS2_DISTROS})"
        raise SourceError(msg)


def msg_type_name(name: str) -> str:
    """``pkg/msg/Type`` for a message type written ``pkg/Type`` (other names unchanged).

    >>> msg_type_name("std_msgs/Float64"), msg_type_name("std_msgs/msg/Float64")
    ('std_msgs/msg/Float64', 'std_msgs/msg/Float64')
    """
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


def valid_type_name(name: str) -> bool:
    """True for a message type name ``pkg/msg/Type`` or ``pkg/Type``."""
    return bool(_TYPE_NAME.match(name))


def cdr_kind(data: bytes) -> str | None:
    """The name of the CDR representation id ``data`` starts with (None: unknown, short).

    >>> cdr_kind(bytes.fromhex("0001 0000")), cdr_kind(bytes.fromhex("0000 0000"))
    ('CDR_LE', 'CDR_BE')
    >>> cdr_kind(bytes(1)), cdr_kind(bytes.fromhex("7b22"))  # too short; JSON text
    (None, None)
    """
    if len(data) < 2:
        return None
    return CDR_KINDS.get(int.from_bytes(data[:2], "big"))


def is_big_endian(data: bytes) -> bool:
    """True when ``data``'s CDR header says its payload is big-endian."""
    kind = cdr_kind(data)
    return kind is not None and kind.endswith("_BE")


def as_little_endian(data: bytes) -> bytes:
    """``data`` with a big-endian CDR representation id rewritten to its little-endian
    twin (the payload untouched; other data returned as is).

    >>> as_little_endian(bytes.fromhex("0000 0000 6666666666660a40")).hex()
    '000100006666666666660a40'
    >>> as_little_endian(bytes.fromhex("0002 0000")).hex()  # PL_CDR_BE -> PL_CDR_LE
    '00030000'
    >>> as_little_endian(bytes.fromhex("0001 0000")).hex()  # little-endian already
    '00010000'
    """
    if len(data) < 2 or data[0] != 0 or data[1] not in _BIG_ENDIAN_LOW:  # the hot path
        return data
    return bytes((0, data[1] | 1)) + bytes(data[2:])


def as_header_says(big_endian: dict[str, str]) -> list[str]:
    """The topics of :attr:`Ros2Definitions.big_endian` decoded big-endian, as their CDR
    header says (not listed in ``cdr_little_endian``)."""
    return [topic for topic, how in big_endian.items() if how.endswith(AS_HEADER_SAYS)]


def byte_order_warnings(big_endian: dict[str, str]) -> list[str]:
    """One report warning per topic decoded big-endian as its CDR header says."""
    return [
        f"topic {topic}: its CDR header says big-endian, as decoded (rare in ROS 2; if its "
        "values look wrong, list it in the topic map's cdr_little_endian)"
        for topic in as_header_says(big_endian)
    ]


def byte_order_hint(err: DockrlError, big_endian: dict[str, str]) -> DockrlError:
    """``err`` (same class) with a hint when it names (``topic X:``) a topic decoded
    big-endian as its CDR header says: garbage values then fail as too large or NaN,
    and the error's own advice (float64, allow_nan) would hide the cause."""
    for topic in as_header_says(big_endian):
        if f"topic {topic}:" in str(err):
            out = type(err)(
                f"{err}; note: the CDR header of {topic} says big-endian (rare in ROS 2): if its "
                "payload is little-endian, list it in the topic map's cdr_little_endian instead"
            )
            out.__cause__ = err.__cause__
            return out
    return err


def is_service_event(msgtype: str) -> bool:
    """True for a ROS 2 service-event type, ``pkg/srv/X_Event``."""
    parts = msgtype.split("/")
    return len(parts) == 3 and parts[1] == "srv" and parts[2].endswith("_Event")


def _fitting(store: Any, msgtype: str, origin: str) -> Decoder:
    """``store``'s CDR decoder for ``msgtype``; a message that does not fit says ``origin``
    first (so a long library message cut for one line keeps it)."""
    from rosbags.serde import SerdeError

    deserialize = store.deserialize_cdr

    def decode(data: bytes) -> Any:
        try:
            return deserialize(data, msgtype)
        except SerdeError as err:
            raise SerdeError(f"{origin}: {err}") from err

    return decode


def store_from_definition(where: str, msgtype: str, fmt: str, text: str) -> Any:
    """A typestore holding ``msgtype`` as the recording defines it (``msg`` or ``idl`` text)."""
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    parsers: dict[str, Callable[[], Any]] = {
        "msg": lambda: get_types_from_msg(text, msgtype),
        "idl": lambda: get_types_from_idl(text),
    }
    if fmt not in parsers:
        msg = f"{where}: type {msgtype}: unknown definition encoding {fmt!r} (ros2msg, ros2idl)"
        raise EncodingError(msg)
    try:
        store = get_typestore(Stores.EMPTY)
        store.register(parsers[fmt]())
        store.get_msgdef(msgtype)  # resolves every nested type now
    except Exception as err:  # rosbags raises several types on bad definitions
        msg = (
            f"{where}: type {msgtype}: cannot use the recording's message definition: "
            f"{describe(err)}"
        )
        raise EncodingError(msg) from err
    return store


def _closure(store: Any, name: str) -> dict[str, Any]:
    """``name``'s definition in ``store`` with every type it uses (a typesdict)."""
    from rosbags.interfaces import Nodetype

    out: dict[str, Any] = {}
    todo = [name]
    while todo:
        current = todo.pop()
        if current in out:
            continue
        out[current] = store.fielddefs[current]
        for _, desc in out[current][1]:
            while desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                desc = desc[1][0]
            if desc[0] == Nodetype.NAME:
                todo.append(desc[1])
    return out


def _srv_parts(where: str, msgtype: str, text: str) -> tuple[str, str, list[str]]:
    """(request text, response text, dependency sections) of a service's definition text.

    The text is the ``.srv`` (request ``---`` response), optionally after a
    ``SRV: pkg/srv/X`` delimiter (rosbag2 since Jazzy), then ``MSG:`` sections
    for the types it uses.
    """
    sections = [s.strip("\n") for s in _SEPARATOR.split(text)]
    sections = [s for s in sections if s.strip()]
    if sections and sections[0].startswith("SRV:"):
        sections[0] = sections[0].partition("\n")[2]
    srv, deps = (sections[0], sections[1:]) if sections else ("", [])
    halves = re.split(r"^---[ \t]*$", srv, flags=re.MULTILINE)
    if len(halves) != 2:
        msg = (
            f"{where}: type {msgtype}: the service-event definition is not a .srv text "
            f"(expected one '---' line between request and response, found {len(halves) - 1})"
        )
        raise EncodingError(msg)
    for dep in deps:
        if not dep.startswith("MSG:"):
            msg = (
                f"{where}: type {msgtype}: unsupported section {dep.splitlines()[0]!r} in the "
                "service definition (only MSG: sections)"
            )
            raise EncodingError(msg)
    return halves[0].strip("\n"), halves[1].strip("\n"), deps


def service_event_store(where: str, msgtype: str, text: str, distro: str) -> tuple[Any, str]:
    """A typestore holding the service event ``msgtype`` rebuilt from its ``.srv`` text, and
    the distribution whose ServiceEventInfo it uses."""
    from rosbags.interfaces import Nodetype
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    pkg, _, event = msgtype.split("/")
    base = event.removesuffix("_Event")
    request, response, deps = _srv_parts(where, msgtype, text)
    tail = "".join(f"\n{'=' * 80}\n{dep}" for dep in deps)
    info_distro = distro if EVENT_INFO in ros2_typestore(distro).fielddefs else EVENT_DISTRO
    names = {part: f"{pkg}/srv/{base}_{part}" for part in ("Request", "Response")}
    try:
        types: dict[str, Any] = {}
        for part, body in (("Request", request), ("Response", response)):
            # parsed as pkg/msg/X_Part: a bare type name then means pkg/msg/Name, as in rosidl
            alias = f"{pkg}/msg/{base}_{part}"
            parsed = dict(get_types_from_msg(f"{body}{tail}\n", alias))
            types[names[part]] = parsed.pop(alias)
            types.update(parsed)
        types[msgtype] = (
            [],
            [
                ("info", (Nodetype.NAME, EVENT_INFO)),
                ("request", (Nodetype.SEQUENCE, ((Nodetype.NAME, names["Request"]), 1))),
                ("response", (Nodetype.SEQUENCE, ((Nodetype.NAME, names["Response"]), 1))),
            ],
        )
        store = get_typestore(Stores.EMPTY)
        store.register(_closure(ros2_typestore(info_distro), EVENT_INFO))
        store.register(types)
        store.get_msgdef(msgtype)
    except Exception as err:  # rosbags raises several types on bad definitions
        msg = (
            f"{where}: type {msgtype}: cannot rebuild the service event from the recording's "
            f".srv text: {describe(err)}"
        )
        raise EncodingError(msg) from err
    return store, info_distro


class Ros2Reports:
    """What a reader of ROS 2 messages (``self.ros2``: its :class:`Ros2Definitions`)
    reports: mixed into the MCAP and rosbag2 readers."""

    ros2: Ros2Definitions

    @property
    def decoded_with(self) -> dict[str, str]:
        """Topic -> its definition, for those not decoded with the recording's own."""
        return self.ros2.notes

    @property
    def cdr_big_endian(self) -> dict[str, str]:
        """Topic -> how it was decoded, for decoded ``cdr`` topics whose first message's
        CDR header says big-endian."""
        return self.ros2.big_endian


class Ros2Definitions:
    """The ROS 2 definitions of one recording's topics (see the module docstring).

    ``distro``: the typestore's distribution (a bag's metadata may set it after
    opening); ``typestore_types``: types always decoded from that typestore;
    ``cdr_little_endian``: topics decoded little-endian whatever their CDR
    header says; ``notes``: topic -> where its definition came from, for cases
    1-3; ``big_endian``: topic -> how it was decoded, for the topics whose first
    decoded message has a big-endian CDR header.
    """

    def __init__(
        self,
        distro: str = DEFAULT_ROS_DISTRO,
        typestore_types: Iterable[str] = (),
        cdr_little_endian: Iterable[str] = (),
    ) -> None:
        check_distro(distro)
        self.distro = distro
        self.typestore_types = frozenset(msg_type_name(t) for t in typestore_types)
        self.cdr_little_endian = frozenset(cdr_little_endian)
        self.notes: dict[str, str] = {}
        self.big_endian: dict[str, str] = {}

    def byte_order(self, topic: str, first: bytes, decoder: Decoder) -> Decoder:
        """``decoder`` for ``topic``, whose first decoded message is ``first``: noted in
        :attr:`big_endian` when its header says big-endian; for a topic of
        ``cdr_little_endian``, wrapped to rewrite every big-endian header to little-endian."""
        big = is_big_endian(first)
        listed = topic in self.cdr_little_endian
        if big:
            how = AS_LITTLE_ENDIAN if listed else AS_HEADER_SAYS
            self.big_endian[topic] = f"{cdr_kind(first)} header: {how}"
        if not listed:
            return decoder
        return lambda data: decoder(as_little_endian(data))

    def _from_typestore(self, where: str, topic: str, msgtype: str, why: str) -> Decoder:
        store = ros2_typestore(self.distro)
        if msgtype not in store.fielddefs:
            msg = (
                f"{where}: type {msgtype}: {why} and the ROS 2 {self.distro} typestore does not "
                "know it (try another ros_distro)"
            )
            raise EncodingError(msg)
        self.notes[topic] = f"{msgtype} of the ROS 2 {self.distro} typestore ({why})"
        origin = (
            f"the ROS 2 {self.distro} typestore's definition does not fit (a recording from "
            "another distribution needs its ros_distro)"
        )
        return _fitting(store, msgtype, origin)

    def override(self, where: str, topic: str, msgtype: str, text: str) -> Decoder | None:
        """The decoder for cases 1-3 of the module docstring, or None (case 4)."""
        name = msg_type_name(msgtype)
        if name in self.typestore_types:
            why = "typestore_types names it; the recording's definition is not used"
            return self._from_typestore(where, topic, name, why)
        if not text.strip():
            return self._from_typestore(
                where, topic, name, "the recording carries no message definition"
            )
        if is_service_event(msgtype):
            store, info_distro = service_event_store(where, msgtype, text, self.distro)
            self.notes[topic] = (
                f"{msgtype} rebuilt from the recording's .srv text and {EVENT_INFO} of the "
                f"ROS 2 {info_distro} typestore"
            )
            return _fitting(store, msgtype, "the event rebuilt from the .srv text does not fit")
        return None

    def from_definition(self, where: str, msgtype: str, fmt: str, text: str) -> Decoder:
        """Case 4 with rosbags: the recording's ``msg``/``idl`` definition ``text``."""
        store = store_from_definition(where, msgtype, fmt, text)
        origin = (
            "the recording's own definition does not fit (if it is wrong, typestore_types can "
            "name the type to decode it with the ros_distro typestore)"
        )
        return _fitting(store, msgtype, origin)

    def decoder(
        self, where: str, topic: str, msgtype: str, encoding: str, fmt: str, text: str
    ) -> Decoder:
        """The decoder of a topic of ``msgtype`` with the recording's definition ``text``
        (without :meth:`byte_order`)."""
        if encoding != "cdr":
            msg = f"{where}: serialization format {encoding!r} (supported: cdr)"
            raise EncodingError(msg)
        special = self.override(where, topic, msgtype, text)
        return special if special is not None else self.from_definition(where, msgtype, fmt, text)
