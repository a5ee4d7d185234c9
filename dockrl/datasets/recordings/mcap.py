"""Read MCAP recordings through the official readers and decoders.

:class:`McapSource` opens one file, checks that it is a complete MCAP
(magic at both ends, readable summary) and streams its messages in log-time
(or file) order, one chunk in memory at a time, as :class:`SourceMessage`
objects that decode lazily (a channel's schema is parsed on its first
decode): ROS 2 ``cdr`` (mcap-ros2-support; an empty schema, a
service-event channel or a type of ``typestore_types`` through
:class:`~dockrl.datasets.recordings.ros2_schemas.Ros2Definitions`), ``protobuf``
(mcap-protobuf-support) and ``json`` messages. Every failure of the reader
or a decoder becomes a one-line :class:`~dockrl.errors.McapFormatError` or
:class:`~dockrl.errors.EncodingError` naming the file and topic.

Chunks are inflated here, not by the official reader: each chunk's declared
``uncompressed_size`` (in the chunk index and in the chunk itself) is checked
against :class:`~dockrl.datasets.recordings.limits.Limits` before anything is
inflated, and inflating stops at the declared size
(:func:`~dockrl.datasets.recordings.limits.inflate`), so memory stays bounded
by one capped chunk whatever the file claims.

Field paths and images of any source's messages are read by
:mod:`dockrl.datasets.recordings.messages`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import heapq
import io
import json
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from dockrl.datasets.recordings.limits import Limits, check_chunk_size, inflate
from dockrl.datasets.recordings.model import (
    DEFAULT_ROS_DISTRO,
    ChannelInfo,
    SourceMessage,
    check_order,
    describe,
    require_topics,
)
from dockrl.datasets.recordings.ros2_schemas import Ros2Definitions, Ros2Reports
from dockrl.errors import EncodingError, McapFormatError, SourceError

MAGIC = b"\x89MCAP0\r\n"
__all__ = ["ChannelInfo", "McapSource", "SourceMessage"]


class JsonDecoderFactory:
    """An mcap ``DecoderFactory`` for ``json`` messages (schema ``jsonschema`` or none)."""

    def decoder_for(self, message_encoding: str, schema: Any) -> Callable[[bytes], Any] | None:
        """``json.loads`` for ``json`` messages, else None."""
        if message_encoding != "json":
            return None
        if schema is not None and schema.encoding not in ("jsonschema", ""):
            return None
        return _json_loads


def _json_loads(data: bytes) -> Any:
    return json.loads(bytes(data).decode("utf-8"))


def _decoder_factories() -> list[Any]:
    from mcap_protobuf.decoder import DecoderFactory as ProtobufFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2Factory

    return [Ros2Factory(), ProtobufFactory(), JsonDecoderFactory()]


def _check_file(path: Path, stream: IO[bytes]) -> int:
    """Size of the file after checking that it is a complete MCAP."""
    size = stream.seek(0, 2)
    if size == 0:
        msg = f"{path}: empty file (not an MCAP recording)"
        raise McapFormatError(msg)
    stream.seek(0)
    if stream.read(len(MAGIC)) != MAGIC:
        msg = f"{path}: not an MCAP file (bad magic)"
        raise McapFormatError(msg)
    stream.seek(max(0, size - len(MAGIC)))
    if size < 2 * len(MAGIC) or stream.read(len(MAGIC)) != MAGIC:
        msg = f"{path}: truncated MCAP file (no closing magic; was the recording finished?)"
        raise McapFormatError(msg)
    stream.seek(0)
    return size


class McapSource(Ros2Reports):
    """One MCAP recording; a context manager that closes the file.

    ``channels`` (topic → :class:`ChannelInfo`) comes from the summary (or a
    scan of the file when it has none); :meth:`iter_messages` streams the
    messages of some topics in log-time order (an indexed file stored out of
    order is read in log-time order, chunk by chunk, as the official reader
    does) or in file order (``order="file"``, and always for a file without
    an index: the sync then rejects decreasing log times).

    ``ros_distro`` / ``typestore_types``: the ROS 2 typestore for topics the
    file cannot define (:mod:`~dockrl.datasets.recordings.ros2_schemas`);
    ``cdr_little_endian``: ``cdr`` topics decoded little-endian whatever their
    CDR header says; ``ros2``: those choices shared with a bag's other storage
    files (wins over all three).
    """

    format = "mcap"

    def __init__(
        self,
        path: str | Path,
        *,
        ros_distro: str = DEFAULT_ROS_DISTRO,
        typestore_types: Iterable[str] = (),
        cdr_little_endian: Iterable[str] = (),
        ros2: Ros2Definitions | None = None,
        limits: Limits | None = None,
    ) -> None:
        from mcap.reader import SeekingReader

        self.limits = limits or Limits()
        if ros2 is None:
            ros2 = Ros2Definitions(ros_distro, typestore_types, cdr_little_endian)
        self.ros2 = ros2
        self.path = Path(path)
        try:
            self._stream: IO[bytes] = self.path.open("rb")
        except OSError as err:
            msg = f"{self.path}: cannot open: {err.strerror or err}"
            raise McapFormatError(msg) from err
        try:
            size = self._size = _check_file(self.path, self._stream)
            self._reader = self._guard(
                lambda: SeekingReader(self._stream, validate_crcs=True, record_size_limit=size),
                "cannot read header",
            )
            self._summary = self._guard(self._reader.get_summary, "cannot read summary")
            for ci in self._summary.chunk_indexes if self._summary is not None else ():
                where = f"{self.path}: chunk at byte {ci.chunk_start_offset} (its index)"
                check_chunk_size(where, ci.uncompressed_size, self.limits)
            self.channels = self._guard(self._read_channels, "cannot read channels")
        except BaseException:
            self._stream.close()
            raise
        self._factories = _decoder_factories()
        self._decoders: dict[int, Callable[[bytes], Any]] = {}
        self._built: dict[int, Callable[[bytes], Any]] = {}

    def _guard(self, fn: Callable[[], Any], what: str) -> Any:
        try:
            return fn()
        except SourceError:  # McapFormatError, LimitError: already one line
            raise
        except Exception as err:  # the reader raises many types on corrupt input
            msg = f"{self.path}: corrupt MCAP: {what}: {describe(err)}"
            raise McapFormatError(msg) from err

    def _read_channels(self) -> dict[str, ChannelInfo]:
        out: dict[str, ChannelInfo] = {}
        if self._summary is not None and self._summary.chunk_indexes:
            stats = self._summary.statistics
            counts = stats.channel_message_counts if stats is not None else {}
            for cid, ch in self._summary.channels.items():
                schema = self._summary.schemas.get(ch.schema_id)
                out[ch.topic] = ChannelInfo(
                    ch.topic,
                    ch.message_encoding,
                    schema.name if schema is not None else "",
                    schema.encoding if schema is not None else "",
                    counts.get(cid, 0) if stats is not None else None,
                )
            return out
        # No index: scan linearly (no decoding) to learn the topics.
        self._stream.seek(0)
        for schema, ch, _ in self._linear(None):
            if ch.topic not in out:
                out[ch.topic] = ChannelInfo(
                    ch.topic,
                    ch.message_encoding,
                    schema.name if schema is not None else "",
                    schema.encoding if schema is not None else "",
                    None,
                )
        return out

    @property
    def indexed(self) -> bool:
        """True when the summary has chunk indexes (log-time order is then cheap)."""
        return self._summary is not None and bool(self._summary.chunk_indexes)

    @property
    def stored_out_of_order(self) -> bool:
        """True when the chunk index shows chunks whose log-time ranges go back in file
        order (the file is then read sorted; within one chunk this is not detected)."""
        if not self.indexed:
            return False
        assert self._summary is not None
        latest = None
        for ci in sorted(self._summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if latest is not None and ci.message_start_time < latest:
                return True
            latest = ci.message_end_time if latest is None else max(latest, ci.message_end_time)
        return False

    def require_topics(self, topics: Iterable[str], *, nonempty: Iterable[str] = ()) -> None:
        """Raise TopicMapError naming the first mapped topic that is missing (or empty,
        among ``nonempty``)."""
        require_topics(self, topics, nonempty=nonempty)

    def _lazy_decoder(self, schema: Any, channel: Any) -> Callable[[bytes], Any]:
        """A decoder built on its first call, so an unused channel's schema is never parsed
        (a ``cdr`` channel's first message also sets its byte order:
        ``Ros2Definitions.byte_order``)."""
        cached = self._decoders.get(channel.id)
        if cached is not None:
            return cached

        def decode(data: bytes) -> Any:
            real = self._built.get(channel.id)
            if real is None:
                real = self._decoder(schema, channel)
                if channel.message_encoding == "cdr":
                    real = self.ros2.byte_order(channel.topic, data, real)
                self._built[channel.id] = real
            return real(data)

        self._decoders[channel.id] = decode
        return decode

    def _decoder(self, schema: Any, channel: Any) -> Callable[[bytes], Any]:
        if (
            channel.message_encoding == "cdr"
            and schema is not None
            and schema.encoding == "ros2msg"
        ):
            # an empty schema would decode to objects without fields: the typestore's instead
            text = bytes(schema.data).decode("utf-8", errors="replace")
            where = f"{self.path}: topic {channel.topic}"
            special = self.ros2.override(where, channel.topic, schema.name, text)
            if special is not None:
                return special
        decoder: Callable[[bytes], Any] | None = None
        for factory in self._factories:
            try:
                # the ros2msg parser prints its complaints; keep them out of the CLI output
                with (
                    contextlib.redirect_stdout(io.StringIO()),
                    contextlib.redirect_stderr(io.StringIO()),
                ):
                    decoder = factory.decoder_for(channel.message_encoding, schema)
            except Exception as err:  # a schema the decoder cannot parse
                msg = (
                    f"{self.path}: topic {channel.topic}: cannot use schema "
                    f"{getattr(schema, 'name', None)!r}: {describe(err)}"
                )
                raise EncodingError(msg) from err
            if decoder is not None:
                break
        if decoder is None:
            schema_desc = (
                "no schema" if schema is None else f"schema {schema.name!r} ({schema.encoding!r})"
            )
            msg = (
                f"{self.path}: topic {channel.topic}: unknown message encoding "
                f"{channel.message_encoding!r} with {schema_desc} (supported: cdr/ros2msg, "
                "protobuf, json)"
            )
            raise EncodingError(msg)
        return decoder

    def iter_messages(
        self, topics: Iterable[str], *, order: str = "log_time"
    ) -> Iterator[SourceMessage]:
        """Messages of ``topics`` in ``order`` (see the class docstring)."""
        check_order(self.path, order)
        wanted = sorted(set(topics))
        self._stream.seek(0)
        if order == "log_time" and self.indexed and not self.stored_out_of_order:
            it: Iterator[Any] = self._chunk_sorted(set(wanted))
        elif order == "log_time" and self.indexed:
            it = self._merged(set(wanted))  # overlapping chunks: merged by log time
        else:
            # A linear pass, one chunk in memory at a time. (The seeking reader's
            # file-order mode reads every chunk before yielding the first message.)
            it = self._linear(set(wanted))
        path = str(self.path)
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except SourceError:
                raise
            except Exception as err:  # corrupt chunk, CRC mismatch, bad record ...
                msg = f"{self.path}: corrupt MCAP: {describe(err)}"
                raise McapFormatError(msg) from err
            schema, channel, message = item
            yield SourceMessage(
                path,
                channel.topic,
                message.log_time,
                message.data,
                self._lazy_decoder(schema, channel),
            )

    def _chunk_sorted(self, wanted: set[str]) -> Iterator[tuple[Any, Any, Any]]:
        """Chunks in file order, each one's messages sorted by log time (stable).

        Only for files whose chunks' log-time ranges do not overlap, where this
        is the log-time order; one chunk in memory at a time, no heap.
        """
        summary = self._summary
        assert summary is not None
        ids = {cid for cid, ch in summary.channels.items() if ch.topic in wanted}
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if ci.message_index_offsets and not ids.intersection(ci.message_index_offsets):
                continue  # the chunk holds none of the wanted channels
            msgs = sorted(self._indexed_chunk(ci, ids), key=lambda m: m.log_time)
            for m in msgs:
                channel = summary.channels[m.channel_id]
                yield summary.schemas.get(channel.schema_id), channel, m

    def _indexed_chunk(self, ci: Any, ids: set[int]) -> list[Any]:
        """The messages of ``ids`` in the chunk ``ci`` points at (in chunk order)."""
        from mcap.data_stream import ReadDataStream
        from mcap.records import Chunk, Message

        self._stream.seek(ci.chunk_start_offset + 1 + 8)  # opcode + record length
        chunk = Chunk.read(ReadDataStream(self._stream))
        records = self._chunk_records(chunk, f"at byte {ci.chunk_start_offset}")
        return [r for r in records if isinstance(r, Message) and r.channel_id in ids]

    def _chunk_records(self, chunk: Any, where: str) -> list[Any]:
        """The records of a chunk, inflated no further than its capped declared size."""
        from mcap.stream_reader import breakup_chunk

        size = chunk.uncompressed_size
        check_chunk_size(f"{self.path}: chunk {where}", size, self.limits)  # not corrupt: big
        where = f"{self.path}: corrupt MCAP: chunk {where}"
        raw = inflate(where, chunk.compression, chunk.data, size, self.limits, McapFormatError)
        return breakup_chunk(dataclasses.replace(chunk, compression="", data=raw), True)

    def _merged(self, wanted: set[str]) -> Iterator[tuple[Any, Any, Any]]:
        """Messages of overlapping chunks in log-time order, as the official reader
        merges them (ties by chunk offset, then position in the chunk)."""
        summary = self._summary
        assert summary is not None
        ids = {cid for cid, ch in summary.channels.items() if ch.topic in wanted}
        heap: list[tuple[int, int, int, Any]] = []
        for ci in summary.chunk_indexes:
            if not ci.message_index_offsets or ids.intersection(ci.message_index_offsets):
                heap.append((ci.message_start_time, ci.chunk_start_offset, -1, ci))
        heapq.heapify(heap)
        while heap:
            _, offset, index, item = heapq.heappop(heap)
            if index >= 0:
                channel = summary.channels[item.channel_id]
                yield summary.schemas.get(channel.schema_id), channel, item
                continue
            for i, m in enumerate(self._indexed_chunk(item, ids)):
                heapq.heappush(heap, (m.log_time, offset, i, m))

    def _linear(self, wanted: set[str] | None) -> Iterator[tuple[Any, Any, Any]]:
        """Messages of ``wanted`` topics (None: all) in file order, from the stream's
        current position; one chunk in memory at a time."""
        from mcap.records import Channel, Chunk, Message, Schema
        from mcap.stream_reader import StreamReader

        reader = StreamReader(
            self._stream, emit_chunks=True, validate_crcs=True, record_size_limit=self._size
        )
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        n_chunks = 0
        for record in reader.records:
            inner = [record]
            if isinstance(record, Chunk):
                n_chunks += 1
                inner = self._chunk_records(record, f"#{n_chunks} in file order")
            for r in inner:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Message):
                    channel = channels.get(r.channel_id)
                    if channel is not None and (wanted is None or channel.topic in wanted):
                        yield schemas.get(channel.schema_id), channel, r

    def close(self) -> None:
        """Close the file."""
        self._stream.close()

    def __enter__(self) -> McapSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
