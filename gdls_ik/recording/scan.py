"""The damage-tolerant scan of gdls_ik MCAP recordings (docs/recording.md): one forward pass over the files of a
run, chunk by chunk, every chunk checked — the part of reading no library does.

Each file's stored CRCs are checked first (:func:`gdls_ik.recording.integrity.verify`; the tests hold it
to mcap's own CRC validation); what that finds decides what is trusted: a file whose
data-section CRC fails while every chunk passes its own had a record outside the chunks altered (the metadata,
the header, an index), so its metadata is not used; a summary whose CRC fails is not used (the chunks hold
the schemas and channels too). Each case is a line of ``problems``.

:class:`Scanner` then walks a file record by record and hands out each chunk's messages as a :class:`Block`
(the decompressed chunk and per-message arrays: channel, times, where the bytes are), so a consumer keeps
only what it decodes. Every chunk is checked before anything in it is used — its header consistent, its
decompressed size (bounded: at most :data:`~gdls_ik.recording.integrity.MAX_CHUNK` declared, and
:func:`~gdls_ik.recording.integrity.decompress` within it) and CRC-32 the ones it declares
— and a chunk that fails is reported as a :class:`Damage` with its time span and skipped, never turned into
numbers; reading goes on at the next record that checks out (found by scanning forward when the damage hit a
record's length). A torn tail (a killed writer: no footer) is read up to the tear. A message repeating an
earlier sequence number of its channel in its file (a duplicated chunk) is dropped, and so is a file that
duplicates another of the run (:func:`gdls_ik.recording.runs.distinct_files`), each with a note.

**Channels across files.** A file's schema and channel ids are its own: the recorder's writer numbers channels
in the order of their first message in each file (:mod:`gdls_ik.recording.file_writer`), and starts each file's
sequence numbers at 1. The scan gives the run one id per channel — the first file's, or the next free one —
matched by topic, message encoding and schema; :attr:`Scanner.channels` and :attr:`Block.channel` hold these.
A message whose channel record its file lost (a damaged chunk, no usable summary) is on an id no channel
has (above 0xFFFF), counted in a problem, never guessed from another file — but in files of the Python writer
before it (header library ``gdls_ik …``), which gave a channel the same id in every file of a run and numbered
its messages on across them: consecutive such files share one mapping of ids and one repeat check, so an id a
file lost takes its topic in the earlier files.

It is one module of ~500 lines because it is one pass: the record walk, the chunk checks, the forward resync
after damage and the per-channel sequence check all move one file position and one set of seen sequences.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Header, Metadata, Schema
from numpy.typing import NDArray

from gdls_ik.recording.format import KNOWN_TYPES, MAGIC, METADATA_NAME
from gdls_ik.recording.integrity import MAX_CHUNK, MAX_RECORD, Integrity, decompress, verify
from gdls_ik.recording.opening import RecordingError, open_regular
from gdls_ik.recording.runs import distinct_files

# MCAP opcodes (https://mcap.dev/spec)
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_METADATA, OP_DATA_END = 0x0C, 0x0F
_KNOWN_OPCODES = frozenset(range(0x01, 0x10))
_RECORD = struct.Struct("<BQ")
_LENGTH = struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression string length
_FOOTER_SIZE = 9 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc
_COMPRESSIONS = {b"", b"zstd", b"lz4"}
_SCAN_WINDOW = 1 << 20
#: The records the scan reads (the others are skipped over: a 300 MB attachment costs no memory).
_READ_OPCODES = frozenset({OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_METADATA})
#: The largest header, schema, channel or metadata record read (bytes): the recorder's are kilobytes (its
#: metadata holds the robot model, ~1 MB for a URDF of 1000 links), so memory stays bounded by this and the chunks.
MAX_DEFINITION = 16 << 20
#: A chunk record above this holds more than a MAX_CHUNK chunk can compress to (with room for its head); a loose
#: message is held to it too.
_MAX_CHUNK_RECORD = MAX_CHUNK + (1 << 20)
#: Sequence numbers are MCAP's u32: one more than half the range below the last one is a wrap, not a repeat.
_HALF_RANGE = 1 << 31
#: The header library of the Python writer before mcap-rust: one channel id a topic in every file of a run.
LEGACY_LIBRARY = "gdls_ik "
#: Where a message whose file has no channel record for its id goes: ``_UNKNOWN_CHANNEL + id`` (no channel's id).
_UNKNOWN_CHANNEL = 1 << 16


@dataclass(frozen=True)
class Damage:
    """A part of a file that could not be used: a chunk failing its checks (skipped), or the torn tail.

    ``start_ns``/``end_ns``: the log times it spans (from the chunk's header, or the messages read on either
    side when the header itself is damaged); 0 when unknown.
    """

    file: Path
    offset: int
    reason: str
    start_ns: int = 0
    end_ns: int = 0
    torn: bool = False


@dataclass
class Block:
    """The messages of one chunk in file order: ``data`` holds the decompressed records; message ``i`` is on
    channel ``channel[i]``, its bytes are ``data[start[i]:end[i]]``."""

    data: bytes
    channel: NDArray[np.int64]
    log_time: NDArray[np.int64]
    publish_time: NDArray[np.int64]
    start: NDArray[np.int64]
    end: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.channel)

    def message(self, i: int) -> bytes:
        return self.data[int(self.start[i]) : int(self.end[i])]

    def at_any_offset(self, kind: str) -> NDArray[Any]:
        """``data`` as values of ``kind`` ('<u8', '<f8', '<u4', 'u1') starting at every byte offset (a view, no
        copy): element ``i`` is the value stored at byte ``i``."""
        size = np.dtype(kind).itemsize
        count = max(len(self.data) - size + 1, 0)
        return np.ndarray((count,), dtype=kind, buffer=self.data, strides=(1,))

    @classmethod
    def concat(cls, blocks: list[Block]) -> Block:
        """One block of several (fewer, larger numpy operations for whoever reads them)."""
        if len(blocks) == 1:
            return blocks[0]
        shifts = np.cumsum([0] + [len(b.data) for b in blocks[:-1]])
        return cls(
            b"".join(b.data for b in blocks),
            np.concatenate([b.channel for b in blocks]),
            np.concatenate([b.log_time for b in blocks]),
            np.concatenate([b.publish_time for b in blocks]),
            np.concatenate([b.start + shift for b, shift in zip(blocks, shifts, strict=True)]),
            np.concatenate([b.end + shift for b, shift in zip(blocks, shifts, strict=True)]),
        )


def _read_with(record: Any, body: bytes) -> Any:
    return record.read(ReadDataStream(io.BytesIO(body)))


class Scanner:
    """One forward pass over the files of a run: iterate :meth:`blocks`; meanwhile ``header``, ``schemas``,
    ``channels``, ``metadata`` (the ``gdls_ik`` record), ``damage`` and ``problems`` fill in, and ``complete``
    says whether every file ended with its footer."""

    def __init__(self, files: list[Path], *, check_crcs: bool = True) -> None:
        """``files``: the run's files in order (a duplicate of another is dropped with a note); ``check_crcs``:
        check each file's stored CRCs first (:func:`~gdls_ik.recording.integrity.verify`)."""
        self.files, self.problems = distinct_files(files)
        self.check_crcs = check_crcs
        self.header: Header | None = None
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.metadata: dict[str, str] = {}
        self.damage: list[Damage] = []
        self.integrity: dict[Path, Integrity] = {}
        self.footers = 0
        self.bytes_read = 0
        self._last_end_ns = 0  # log time of the last good message: where a damaged span starts
        self._pending: list[tuple[Path, int, str, bool]] = []  # damage whose end is the next good message
        self._trust_metadata = True
        self._last_sequence: dict[int, int] = {}  # channel → the highest sequence number read on it in this file
        self.repeated = 0
        # The current file's ids → the run's (the earlier writer's consecutive files: theirs), the run's by what they are.
        self._file_schemas: dict[int, int] = {}
        self._file_channels: dict[int, int] = {}
        self._schema_ids: dict[tuple[str, str, bytes], int] = {}
        self._channel_ids: dict[tuple[str, str, int], int] = {}
        self._file_legacy = False  # the current file is the earlier writer's (see the module docstring)
        self.unattributed = 0  # messages on an id their file has no channel record of

    @property
    def complete(self) -> bool:
        return self.footers == len(self.files)

    def blocks(self) -> Iterator[Block]:
        for path in self.files:
            stream = open_regular(path)
            with stream:
                if stream.read(len(MAGIC)) != MAGIC:
                    if path == self.files[0]:
                        raise RecordingError(f"{path} is not an MCAP file (it does not start with the MCAP magic bytes)")
                    self.problems.append(f"{path.name} is not an MCAP file: skipped")
                    continue
                size = os.fstat(stream.fileno()).st_size
                legacy = _header_library(stream).startswith(LEGACY_LIBRARY)
                if not (legacy and self._file_legacy):  # mcap-rust numbers each file's channels and sequences
                    self._file_schemas, self._file_channels, self._last_sequence = {}, {}, {}
                self._file_legacy = legacy
                use_summary = self._check(stream, size, path)
                if use_summary:
                    self._summary(stream, size, path)
                stream.seek(len(MAGIC))
                yield from self._file(stream, size, path)
                self.bytes_read += size
        self._close_pending(0)
        if self.unattributed:
            self.problems.append(
                f"{self.unattributed} message(s) on a channel whose record their file lost (a damaged chunk, no "
                "usable summary): not attributed to any topic"
            )
        if self.repeated:
            self.problems.append(
                f"{self.repeated} message(s) repeating an earlier sequence number of their channel (a duplicated "
                "chunk or record): dropped"
            )

    # -- what mcap's reader says of a file ---------------------------------------------------------------
    def _check(self, stream: BinaryIO, size: int, path: Path) -> bool:
        """Check ``path``'s stored CRCs, decide what of it is trusted, say so; returns whether its summary may
        be used."""
        self._trust_metadata = True
        if not self.check_crcs:
            return True
        integrity = _verified(stream, size)
        self.integrity[path] = integrity
        if integrity.data_crc == "mismatch":
            probe = Scanner([path], check_crcs=False)  # are the chunks, each with its own CRC, intact?
            for _ in probe.blocks():
                pass
            if any(not d.torn for d in probe.damage):
                self.problems.append(
                    f"{path.name}: the data-section CRC fails; the damaged chunks noted explain it, but its "
                    "metadata cannot be verified"
                )
            else:
                self._trust_metadata = False
                self.problems.append(
                    f"{path.name}: the data-section CRC fails and every chunk passes its own: records outside the "
                    "chunks' own checks were altered, added or removed (the metadata, the header, an index, a "
                    "repeated chunk); its metadata is not used"
                )
        elif integrity.error and integrity.error != "the file ends without a footer":
            self.problems.append(f"{path.name}: its CRCs cannot be checked ({integrity.error}): read with the damage scan")
        if integrity.summary_crc == "mismatch":
            self.problems.append(f"{path.name}: the summary CRC fails: its schemas and channels are not used (the chunks')")
            return False
        return True

    # -- one file ------------------------------------------------------------------------------------------
    def _file(self, stream: BinaryIO, size: int, path: Path) -> Iterator[Block]:
        offset = len(MAGIC)
        while True:
            head = stream.read(9)
            if not head:
                self._torn(path, offset, "file ends without a footer (the writer did not finish)")
                return
            if len(head) < 9:
                self._torn(path, offset, "file ends in a partial record")
                return
            opcode, length = _RECORD.unpack(head)
            end = offset + 9 + length
            if opcode not in _KNOWN_OPCODES or length > MAX_RECORD or end > size:
                following = self._resync(stream, size, offset + 1)
                if following is None:
                    self._torn(path, offset, "file ends in a partial or damaged record")
                    return
                self._damaged(path, offset, f"damaged record (opcode {opcode:#x}, length {length}): skipped to byte {following}")
                offset = following
                stream.seek(offset)
                continue
            if opcode not in _READ_OPCODES:  # indexes, statistics, attachments…: not needed, never read into memory
                offset = end
                stream.seek(offset)
                continue
            bound = _MAX_CHUNK_RECORD if opcode in (OP_CHUNK, OP_MESSAGE) else MAX_DEFINITION
            if length > bound:  # read whole it would take that much memory: another writer's, or damage
                self._damaged(
                    path, offset, f"a record of {length} bytes (opcode {opcode:#x}), above the {bound} read here: skipped"
                )
                offset = end
                stream.seek(offset)
                continue
            body = stream.read(length)
            if len(body) < length:
                self._torn(path, offset, "file ends in a partial record")
                return
            offset = end
            if opcode == OP_CHUNK:
                block = self._chunk(body, path, offset - 9 - length)
                if block is not None:
                    yield block
            elif opcode == OP_MESSAGE:
                block = self._records(body, 0, len(body), path, offset, loose=True)
                if block is not None:
                    yield block
            elif opcode in (OP_HEADER, OP_SCHEMA, OP_CHANNEL, OP_METADATA):
                try:
                    self._definition(opcode, body)
                except Exception as error:  # noqa: BLE001 - mcap's parsers raise anything on bad bytes
                    self._damaged(path, offset - 9 - length, f"unreadable record {opcode:#x} ({type(error).__name__}): skipped")
            elif opcode == OP_FOOTER:
                self.footers += 1
                return
            # the others (indexes, statistics, data end, summary offsets, attachments) are not needed

    def _definition(self, opcode: int, body: bytes) -> None:
        if opcode == OP_HEADER:
            header = _read_with(Header, body)
            self.header = self.header or header
        elif opcode == OP_SCHEMA:
            schema = _read_with(Schema, body)
            if schema.id not in self._file_schemas:  # a file repeats its schemas in the summary
                what = (schema.name, schema.encoding, bytes(schema.data))
                run_id = self._schema_ids.get(what)
                if run_id is None:
                    run_id = self._schema_ids[what] = _free_id(schema.id, self.schemas)
                    self.schemas[run_id] = Schema(id=run_id, name=schema.name, encoding=schema.encoding, data=schema.data)
                self._file_schemas[schema.id] = run_id
        elif opcode == OP_CHANNEL:
            channel = _read_with(Channel, body)
            if channel.id not in self._file_channels:
                schema_id = self._file_schemas.get(channel.schema_id, 0) if channel.schema_id else 0
                key = (channel.topic, channel.message_encoding, schema_id)
                run_id = self._channel_ids.get(key)
                if run_id is None:
                    run_id = self._channel_ids[key] = _free_id(channel.id, self.channels)
                    self.channels[run_id] = Channel(
                        id=run_id,
                        topic=channel.topic,
                        message_encoding=channel.message_encoding,
                        metadata=channel.metadata,
                        schema_id=schema_id,
                    )
                self._file_channels[channel.id] = run_id
        elif opcode == OP_METADATA:
            record = _read_with(Metadata, body)
            trusted = self._trust_metadata
            if trusted and record.name == METADATA_NAME and not self.metadata:  # every file of a split run repeats it
                self.metadata.update(record.metadata)

    def _summary(self, stream: BinaryIO, size: int, path: Path) -> None:
        """Schemas and channels from the summary of a complete file (they are in its first chunk too, but that
        chunk may be the damaged one). Anything unexpected: ignored, the data section decides."""
        if size < len(MAGIC) * 2 + _FOOTER_SIZE:
            return
        try:
            stream.seek(size - len(MAGIC) - _FOOTER_SIZE)
            tail = stream.read(_FOOTER_SIZE + len(MAGIC))
            if tail[-len(MAGIC) :] != MAGIC or tail[0] != OP_FOOTER:
                return
            summary_start, _, _ = struct.unpack_from("<QQI", tail, 9)
            footer_at = size - len(MAGIC) - _FOOTER_SIZE
            if not len(MAGIC) < summary_start < footer_at or footer_at - summary_start > MAX_RECORD:
                return
            offset = summary_start
            stream.seek(offset)
            while offset < footer_at:
                opcode, length = _RECORD.unpack(stream.read(9))
                if offset + 9 + length > footer_at:
                    return
                if opcode in (OP_SCHEMA, OP_CHANNEL):
                    self._definition(opcode, stream.read(length))
                else:
                    stream.seek(length, io.SEEK_CUR)
                offset += 9 + length
                if opcode not in (OP_SCHEMA, OP_CHANNEL) and self.channels:
                    return  # schemas and channels come first in a summary; the rest are indexes
        except Exception:  # noqa: BLE001 - a damaged summary: the data section has them too
            return

    # -- chunks --------------------------------------------------------------------------------------------
    @staticmethod
    def _chunk_header(body: bytes | memoryview, length: int) -> tuple[int, int, int, int, bytes, int] | None:
        """(start, end, uncompressed size, crc, compression, offset of the records) if the header is consistent."""
        if length < 36:
            return None
        start, end, uncompressed, crc, name_length = _CHUNK_HEAD.unpack_from(body, 0)
        if name_length > 4 or length < 36 + name_length + 8:
            return None
        compression = bytes(body[32 : 32 + name_length])
        (records_length,) = struct.unpack_from("<Q", body, 32 + name_length)
        records_at = 40 + name_length
        if compression not in _COMPRESSIONS or records_at + records_length != length or start > end:
            return None
        if uncompressed > MAX_RECORD or (not compression and uncompressed != records_length):
            return None
        return start, end, uncompressed, crc, compression, records_at

    def _chunk(self, body: bytes, path: Path, offset: int) -> Block | None:
        header = self._chunk_header(body, len(body))
        if header is None:
            self._damaged(path, offset, "chunk with an inconsistent header: skipped")
            return None
        start, end = header[0], header[1]
        data = self._decompressed(body, header)
        if isinstance(data, str):
            self._damaged(path, offset, f"chunk {data}: skipped", start, end)
            return None
        return self._records(data, 0, len(data), path, offset)

    @staticmethod
    def _decompressed(body: bytes | memoryview, header: tuple[int, int, int, int, bytes, int]) -> bytes | str:
        """The chunk's records, or what is wrong with them (a decompression error, a size or CRC mismatch)."""
        _, _, uncompressed, crc, compression, records_at = header
        if uncompressed > MAX_CHUNK:
            return (
                f"declares {uncompressed} bytes uncompressed, more than the {MAX_CHUNK} the review reads in a chunk "
                "(gdls_ik writes chunks of its recording.chunk_size, 64 KiB by default, plus one message)"
            )
        raw = body[records_at:]
        try:
            data = decompress(compression, raw, uncompressed)  # at most uncompressed + 1 bytes, any codec
        except Exception as error:  # noqa: BLE001 - zstd/lz4 raise their own errors on bad input
            return f"does not decompress ({type(error).__name__})"
        if len(data) > uncompressed:
            return f"decompresses to more than the {uncompressed} bytes it declares"
        if len(data) != uncompressed:
            return f"decompresses to {len(data)} bytes, not the {uncompressed} it declares"
        if crc and zlib.crc32(data) != crc:
            return "fails its CRC"
        return data

    def _records(self, data: bytes, position: int, stop: int, path: Path, offset: int, loose: bool = False) -> Block | None:
        """The messages of a chunk's records (schemas and channels taken as they come); ``loose``: ``data`` is
        one message record's body outside any chunk.

        The loop only finds where the records are; their fields are then read for all messages at once."""
        if loose:
            if stop < 22:
                self._damaged(path, offset, "message record too short: skipped")
                return None
            data = _RECORD.pack(OP_MESSAGE, stop) + data  # as inside a chunk
            stop += 9
            position = 0
        positions: list[int] = []
        append = positions.append
        length_at = _LENGTH.unpack_from
        try:
            while position < stop:
                append(position)
                position += 9 + length_at(data, position + 1)[0]
        except struct.error:  # fewer than 9 bytes left
            position = stop + 1
        if position > stop:
            positions.pop()
            self._damaged(path, offset, "chunk ends inside a record (its CRC is not set): rest skipped")
        if not positions:
            return None
        buffer = np.frombuffer(data, np.uint8)
        at = np.array(positions, dtype=np.int64)
        opcodes = buffer[at]
        ends = np.append(at[1:], position if position <= stop else at[-1])
        if position > stop and len(at):  # the last complete record ends where the next one starts
            ends[-1] = at[-1] + 9 + int(_LENGTH.unpack_from(data, int(at[-1]) + 1)[0])
        for i in np.flatnonzero(opcodes != OP_MESSAGE):
            if opcodes[i] in (OP_SCHEMA, OP_CHANNEL):
                try:
                    self._definition(int(opcodes[i]), data[int(at[i]) + 9 : int(ends[i])])
                except Exception as error:  # noqa: BLE001 - see _file
                    self._damaged(path, offset, f"unreadable record in a chunk ({type(error).__name__})")
        messages = (opcodes == OP_MESSAGE) & (ends - at >= 9 + 22)
        at, ends = at[messages], ends[messages]
        if not len(at):
            return None

        block = Block(data, at, at, at, at + 9 + 22, ends)
        u64 = block.at_any_offset("<u8")
        block.channel = self._run_channels(block.at_any_offset("<u2")[at + 9])
        block.log_time = u64[at + 9 + 6].astype(np.int64)  # uint64 in the file; any real time fits int64
        block.publish_time = u64[at + 9 + 14].astype(np.int64)
        block = self._without_repeats(block, block.at_any_offset("<u4")[at + 9 + 2].astype(np.int64))
        if not len(block):
            return None
        self.unattributed += int(np.count_nonzero(block.channel >= _UNKNOWN_CHANNEL))
        log_times = block.log_time
        self._close_pending(int(log_times.min()))
        self._last_end_ns = max(self._last_end_ns, int(log_times.max()))
        return block

    def _run_channels(self, ids: NDArray[np.uint16]) -> NDArray[np.int64]:
        """The run's channel ids of a file's (``_UNKNOWN_CHANNEL + id`` for one the file has no record of)."""
        found, inverse = np.unique(ids, return_inverse=True)
        mapping = self._file_channels
        table = np.array([mapping.get(int(i), _UNKNOWN_CHANNEL + int(i)) for i in found], dtype=np.int64)
        return table[inverse.reshape(-1)]

    def _without_repeats(self, block: Block, sequence: NDArray[np.int64]) -> Block:
        """``block`` without the messages whose sequence number (> 0: numbered) is at most the highest one
        read before on their channel — a chunk or record read twice. A wrap of the u32 is not a repeat."""
        keep = np.ones(len(block), dtype=bool)
        for channel in np.unique(block.channel):
            mine = np.flatnonzero(block.channel == channel)
            numbers = sequence[mine]
            before = np.maximum.accumulate(np.concatenate([[self._last_sequence.get(int(channel), 0)], numbers]))[:-1]
            repeat = (numbers > 0) & (numbers <= before) & (before - numbers < _HALF_RANGE)
            keep[mine[repeat]] = False
            self._last_sequence[int(channel)] = int(max(before[-1], numbers[-1])) if len(numbers) else 0
        if keep.all():
            return block
        self.repeated += int((~keep).sum())
        return Block(
            block.data, block.channel[keep], block.log_time[keep], block.publish_time[keep], block.start[keep], block.end[keep]
        )

    def _resync(self, stream: BinaryIO, size: int, offset: int) -> int | None:
        """The offset of the next chunk at or after ``offset`` that passes every check, else None."""
        head = 9 + 48  # opcode, length and enough of the body to judge a candidate cheaply
        while offset + head <= size:
            stream.seek(offset)
            window = stream.read(_SCAN_WINDOW + head)
            limit = len(window) - head + 1  # candidates whose head lies inside the window
            i = window.find(b"\x06", 0, max(limit, 0))
            while i != -1:
                (length,) = struct.unpack_from("<Q", window, i + 1)
                candidate = offset + i
                fits = length <= MAX_RECORD and candidate + 9 + length <= size
                if fits and self._chunk_header_prefix_ok(window[i + 9 : i + head], length):
                    stream.seek(candidate + 9)
                    body = stream.read(length)
                    header = self._chunk_header(body, length)
                    if header is not None and not isinstance(self._decompressed(body, header), str):
                        return candidate
                i = window.find(b"\x06", i + 1, limit)
            if len(window) < _SCAN_WINDOW + head:
                return None
            offset += limit
        return None

    @staticmethod
    def _chunk_header_prefix_ok(head: bytes, length: int) -> bool:
        """The cheap part of :meth:`_chunk_header` on the first bytes of a candidate chunk's body."""
        if length < 36 or len(head) < 36:
            return False
        start, end, uncompressed, _, name_length = _CHUNK_HEAD.unpack_from(head, 0)
        if name_length > 4 or start > end or uncompressed > MAX_RECORD or len(head) < 40 + name_length:
            return False
        if bytes(head[32 : 32 + name_length]) not in _COMPRESSIONS:
            return False
        (records_length,) = struct.unpack_from("<Q", head, 32 + name_length)
        return bool(40 + name_length + records_length == length)

    # -- damage ----------------------------------------------------------------------------------------------
    def _damaged(self, path: Path, offset: int, reason: str, start_ns: int = 0, end_ns: int = 0) -> None:
        if start_ns or end_ns:
            self.damage.append(Damage(path, offset, reason, start_ns, end_ns))
        else:  # the span is from the last good message to the next one
            self._pending.append((path, offset, reason, False))

    def _torn(self, path: Path, offset: int, reason: str) -> None:
        self.damage.append(Damage(path, offset, reason, self._last_end_ns, 0, torn=True))

    def _close_pending(self, next_ns: int) -> None:
        for path, offset, reason, torn in self._pending:
            self.damage.append(Damage(path, offset, reason, self._last_end_ns, next_ns, torn))
        self._pending.clear()


_VERIFIED: dict[tuple[int, int, int, int], Integrity] = {}


def _header_library(stream: BinaryIO) -> str:
    """The library named in the header record right after the magic ('' if there is none to read); the stream is
    left at the first record."""
    start = stream.tell()
    try:
        head = stream.read(9)
        if len(head) == 9:
            opcode, length = _RECORD.unpack(head)
            if opcode == OP_HEADER and length <= MAX_DEFINITION:
                return str(_read_with(Header, stream.read(length)).library)
    except Exception:  # noqa: BLE001 - a damaged header: the walk reports it
        pass
    finally:
        stream.seek(start)
    return ""


def _free_id(wanted: int, taken: dict[int, Any]) -> int:
    """``wanted`` if no record of the run has it, else the next id after the largest taken."""
    return wanted if wanted not in taken else max(taken) + 1


def _verified(stream: BinaryIO, size: int) -> Integrity:
    """:func:`verify` of the file open as ``stream``, once per file state (device, inode, size, mtime): the
    review reads a run twice."""
    info = os.fstat(stream.fileno())
    key = (info.st_dev, info.st_ino, size, info.st_mtime_ns)
    found = _VERIFIED.get(key)
    if found is None:
        if len(_VERIFIED) > 256:
            _VERIFIED.clear()
        found = _VERIFIED[key] = verify(stream, size)
    return found


def damage_notes(damage: list[Damage], origin_ns: int) -> list[str]:
    """One line per damaged part: where, why, and the time span it covers (s after ``origin_ns``)."""

    def at(ns: int) -> str:
        return f"{(ns - origin_ns) * 1e-9:.2f} s" if ns else "?"

    notes = []
    for d in damage:
        where = f"{d.file.name} byte {d.offset}"
        if d.torn:
            notes.append(f"{where}: {d.reason}; read up to there (last message at {at(d.start_ns)})")
        else:
            notes.append(f"{where}: {d.reason}; messages from {at(d.start_ns)} to {at(d.end_ns)} lost")
    return notes


def check_recording(scanner: Scanner, path: Path, channel_types: dict[int, str], counted: bool) -> None:
    """What makes a file no gdls_ik recording (no header, foreign, nothing readable): raise with the reason."""
    if scanner.header is None:
        raise RecordingError(f"{path}: damaged MCAP file, no readable header")
    if not scanner.metadata and not any(t in KNOWN_TYPES for t in channel_types.values()):
        found = ", ".join(f"{c.topic} ({channel_types.get(i) or 'no schema'})" for i, c in scanner.channels.items())
        found = found or "no channels"
        raise RecordingError(f"{path} is not a gdls_ik recording: no '{METADATA_NAME}' metadata and none of its topics ({found})")
    if not counted:
        raise RecordingError(f"{path}: no readable messages (a writer killed before its first chunk leaves none)")


def channel_types(scanner: Scanner) -> dict[int, str]:
    """Channel id → its schema name ('' without a schema)."""
    out = {}
    for i, channel in scanner.channels.items():
        schema = scanner.schemas.get(channel.schema_id)
        out[i] = schema.name if schema else ""
    return out
