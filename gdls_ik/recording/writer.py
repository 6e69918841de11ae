"""An MCAP writer whose per-message cost is two ``bytearray`` appends: what a 1 kHz node can afford.

The file is what the ``mcap`` library's ``Writer`` writes (https://mcap.dev/spec), with one difference in
placement: Schema and Channel records go into the data section before the chunks, as rosbag2's C++ writer
puts them, rather than into the first chunk — so a damaged chunk never takes a channel's definition with it.

- Messages are packed straight into the chunk in progress (``opcode 0x05, length, channel u16, sequence u32,
  log_time u64, publish_time u64, data``) and indexed per channel as ``(log_time, offset)`` pairs, two
  little-endian u64 each, in a ``bytearray``; the per-message Python is two ``struct`` calls, two appends and a
  few comparisons (1.2 µs, against 3.2 µs through ``mcap.writer.Writer.add_message``, which builds a record
  object per message). :meth:`ChunkedWriter.add_batch` packs a batch in one C call instead
  (``gdls_ik._fast.write_messages``, ~0.2 µs a message), the same bytes into the same chunk state.
- A chunk closes at ``chunk_size`` uncompressed bytes or on :meth:`ChunkedWriter.flush`: the Chunk record
  (zstd, lz4 or none, CRC-32 of the uncompressed records), then its MessageIndex records; its ChunkIndex is
  kept serialized (~100 bytes) for the summary. A message larger than ``chunk_size`` gets a chunk of its own,
  stored uncompressed (MCAP names the compression per chunk), so no single message costs the node a long
  compression.
- :meth:`ChunkedWriter.finish` writes DataEnd, the summary (schemas, channels, Statistics, chunk indexes,
  metadata indexes, each group's SummaryOffset), the Footer with the summary's CRC, and the closing magic.

Every record but Message, MessageIndex and the Chunk's header is serialized by the ``mcap`` library's own
record classes, so the layout of the rare records is the library's.
"""

from __future__ import annotations

import collections
import struct
import zlib
from typing import Any, BinaryIO

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from gdls_ik.compiled import fast
from gdls_ik.recording.format import COMPRESSIONS, MAGIC

_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log_time, publish_time
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, record length, start, end, uncompressed size, CRC
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel, byte length of the (time, offset) pairs
_PAIR = struct.Struct("<QQ")  # a message index entry: log_time, offset of the record in the chunk
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_UINT64_END = 1 << 64


def _compress(kind: str, data: bytes, zstd: Any = None) -> bytes:
    """``data`` compressed as ``kind`` names; ``zstd``: the writer's own zstandard compressor, reused."""
    if kind == "zstd":
        import zstandard

        return (zstd or zstandard.ZstdCompressor()).compress(data)
    if kind == "lz4":
        import lz4.frame

        return bytes(lz4.frame.compress(data))
    return data


def _new_zstd() -> Any:
    import zstandard

    return zstandard.ZstdCompressor()


class ChunkedWriter:
    """One MCAP stream: ``start``, then ``register_schema``/``register_channel``/``add_metadata`` and
    ``add_message`` in any order, ``flush`` to close the chunk in progress, ``finish`` once.

    The stream is only written to, never sought, and ``tell`` is this writer's count of the bytes it wrote.
    Errors of the stream (disk full) propagate: the caller decides what a failed write means.
    """

    def __init__(self, stream: BinaryIO, *, chunk_size: int = 64 * 1024, compression: str = "zstd") -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        self._stream = stream
        self.chunk_size = chunk_size
        self.compression = "" if compression == "none" else compression
        self.written = 0  # bytes handed to the stream
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        # One compressor for every chunk, the same bytes as zstandard.compress, which makes one per call (135
        # against 112 µs for a 64 KiB chunk of a node's messages); a writer's own: one may not serve two threads.
        self._zstd = _new_zstd() if self.compression == "zstd" else None
        self._chunk = bytearray()
        self._span = [_UINT64_END, 0]  # first and last message time of the chunk in progress
        self._indexes: dict[int, bytearray] = {}  # channel → its (log_time, offset) pairs in the chunk, packed
        self._chunk_indexes = bytearray()  # serialized ChunkIndex records, for the summary
        self._metadata_indexes: list[MetadataIndex] = []
        self.chunk_count = 0
        self.message_count = 0
        self.message_start = _UINT64_END
        self.message_end = 0
        self.channel_counts: dict[int, int] = {}

    # -- the data section ---------------------------------------------------------------------------------
    def _write(self, data: bytes | bytearray) -> None:
        self._stream.write(data)
        self.written += len(data)

    def _record(self, record: Header | Schema | Channel | Metadata | DataEnd | Footer) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self._write(builder.end())  # type: ignore[no-untyped-call]

    def start(self, profile: str, library: str) -> None:
        self._write(MAGIC)
        self._record(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._record(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding, schema_id=schema_id, metadata={}
        )
        self._channels.append(channel)
        self.channel_counts[channel.id] = 0
        self._record(channel)
        return channel.id

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        builder = RecordBuilder()
        Metadata(name=name, metadata=values).write(builder)
        data = builder.end()  # type: ignore[no-untyped-call]
        self._metadata_indexes.append(MetadataIndex(offset=self.written, length=len(data), name=name))
        self._write(data)

    def add_message(self, channel: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> None:
        """One serialized message; times in ns (0 ≤ t < 2⁶⁴), ``sequence`` < 2³²."""
        oversized = len(data) > self.chunk_size
        if oversized:  # the chunk in progress first, so the file keeps the messages' order
            self._close_chunk()
        chunk, span = self._chunk, self._span
        index = self._indexes.get(channel)
        if index is None:
            index = self._indexes[channel] = bytearray()
        index += _PAIR.pack(log_time, len(chunk))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIELDS + len(data), channel, sequence, log_time, publish_time)
        chunk += data
        if log_time < span[0]:
            span[0] = log_time
        if log_time > span[1]:
            span[1] = log_time
        if oversized:
            # A message bigger than a chunk (a rogue 2 MB JointState) is stored uncompressed in a chunk of its
            # own: zstd would spend ~15 ms of the node's thread on it, the copy and CRC ~2 ms.
            self._close_chunk(compression="")
        elif len(chunk) >= self.chunk_size:
            self._close_chunk()

    def add_batch(
        self,
        pending: collections.deque[tuple[str, bytes, int | None]],
        channels: dict[str, int],
        stamped: dict[int, bool],
        counts: dict[int, int],
    ) -> int:
        """McapWriter.write for the messages at the left of ``pending`` (key, data, log_time), in C: each one's
        publish time (its header stamp on a ``stamped`` channel), its sequence (``counts`` + 1) and its record,
        popped once written; the chunk is closed when full. Returns how many were written: 0 when the compiled
        path is absent or the first message is not one it takes (None log_time, a message over ``chunk_size``):
        that one is the caller's, through :meth:`add_message`."""
        if fast is None:
            return 0
        written = fast.write_messages(pending, channels, stamped, counts, self._chunk, self._indexes, self._span, self.chunk_size)
        if len(self._chunk) >= self.chunk_size:
            self._close_chunk()
        return written

    def flush(self) -> None:
        """Close the chunk in progress (if it holds a message) and flush the stream (no fsync)."""
        self._close_chunk()
        self._stream.flush()

    def _close_chunk(self, compression: str | None = None) -> None:
        records = bytes(self._chunk)
        if not records:
            return
        start, end = self._span
        compression = self.compression if compression is None else compression
        compressed = _compress(compression, records, self._zstd)
        kind = compression.encode()
        head = _CHUNK_HEAD.pack(
            Opcode.CHUNK,
            8 + 8 + 8 + 4 + 4 + len(kind) + 8 + len(compressed),
            start,
            end,
            len(records),
            zlib.crc32(records),
        )
        chunk_offset = self.written
        self._write(head + _U32.pack(len(kind)) + kind + _U64.pack(len(compressed)))
        self._write(compressed)
        chunk_length = self.written - chunk_offset
        index_offsets: dict[int, int] = {}
        indexes = bytearray()
        for channel, pairs in self._indexes.items():
            index_offsets[channel] = self.written + len(indexes)
            indexes += _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(pairs), channel, len(pairs))
            indexes += pairs
            self.channel_counts[channel] += len(pairs) // _PAIR.size
        self._write(indexes)
        builder = RecordBuilder()
        ChunkIndex(
            message_start_time=start,
            message_end_time=end,
            chunk_start_offset=chunk_offset,
            chunk_length=chunk_length,
            message_index_offsets=index_offsets,
            message_index_length=len(indexes),
            compression=compression,
            compressed_size=len(compressed),
            uncompressed_size=len(records),
        ).write(builder)
        self._chunk_indexes += builder.end()  # type: ignore[no-untyped-call]
        self.chunk_count += 1
        self.message_count += sum(len(pairs) for pairs in self._indexes.values()) // _PAIR.size
        self.message_start = min(self.message_start, start)
        self.message_end = max(self.message_end, end)
        self._chunk = bytearray()
        self._indexes = {}
        self._span = [_UINT64_END, 0]

    # -- the summary --------------------------------------------------------------------------------------
    def finish(self) -> None:
        """The last chunk, DataEnd, the summary and the footer: the file is then complete (the stream stays open)."""
        self._close_chunk()
        self._record(DataEnd(data_section_crc=0))
        summary_start = self.written
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def close_group(opcode: int, begin: int) -> None:
            length = builder.count - begin
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin, group_length=length))

        def group(opcode: int, records: list[Schema] | list[Channel] | list[Statistics] | list[MetadataIndex]) -> None:
            begin = builder.count
            for record in records:
                record.write(builder)
            close_group(opcode, begin)

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        statistics = Statistics(
            message_count=self.message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata_indexes),
            chunk_count=self.chunk_count,
            message_start_time=self.message_start if self.message_count else 0,
            message_end_time=self.message_end,
            channel_message_counts=dict(self.channel_counts),
        )
        group(Opcode.STATISTICS, [statistics])
        begin = builder.count
        builder.write(bytes(self._chunk_indexes))
        close_group(Opcode.CHUNK_INDEX, begin)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()  # type: ignore[no-untyped-call]
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc)
        self._write(summary)
        self._record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc))
        self._write(MAGIC)
        self._stream.flush()
