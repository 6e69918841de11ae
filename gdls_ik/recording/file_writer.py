"""One MCAP file of a recording, written by the ``mcap`` project's Rust writer through the Foxglove SDK.

The file is what rosbag2 and Foxglove read (docs/recording.md): header profile ``ros2``, a schema per message
type, a channel per topic, zstd (or lz4, or no) chunks of ``chunk_size`` uncompressed bytes (64 KiB: a SIGKILL
loses at most the chunk in progress and what came since the last :meth:`RecordingFile.flush`), every chunk
with its CRC-32, the data-section CRC in DataEnd and the summary CRC in the Footer, so a reader can tell a
record altered after writing.

**Why the SDK's writer, not the ``mcap`` Python package's.** ``foxglove.open_mcap`` (the ``foxglove-sdk``
wheel, MIT) is the ``mcap`` project's Rust writer (``mcap-rust``, named in every file's header) bound for Python:
a message costs one call (1.5–2.2 µs back to back) where ``mcap.writer.Writer.add_message`` runs 4–6.8 µs of
Python, and 12–14 µs at a node's 1 kHz pace (``bench/recording_write.py``). What it fixes itself: a schema and a
channel record go into the file with the channel's first message (a topic never published has none), channel
ids follow that order, each file's sequence numbers start at 1, and ``publish_time`` is the ``log_time``
(a stamped message keeps its stamp in its bytes). The review's scan matches channels across a run's files
by topic (:mod:`gdls_ik.recording.scan`).

**Owned while open.** The file is created exclusively (``open(…, "xb")``: a recording never overwrites a file)
and held under an advisory lock (``fcntl.flock``, exclusive) until it is closed, so another process's folder
cap (:mod:`gdls_ik.recording.run`) can see that it is in use: :func:`is_locked`. The SDK writes through this
module's file object (:class:`_Stream`), which keeps the first failure of the stream.

Never raises into its caller after it is opened: the first failure of the stream (disk full, folder removed)
closes the file — readable up to its last complete chunk, like a killed run — and is kept in ``error``. The
SDK does not raise from a message's call when the stream fails under it (it logs a warning on the
``foxglove`` logger, silenced here); :meth:`RecordingFile.write` looks at the stream after each call instead.
"""

from __future__ import annotations

import collections
import contextlib
import fcntl
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from gdls_ik.exceptions import InvalidParameterError
from gdls_ik.recording.format import COMPRESSIONS, MESSAGE_ENCODING, METADATA_NAME, PROFILE, SCHEMA_ENCODING

if TYPE_CHECKING:
    from foxglove._foxglove_py import BaseChannel

# The SDK logs a write that failed under a message's call on the ``foxglove`` logger (and every later message's:
# "attempted another write after a write method failed"); RecordingFile reports the failure itself, through the
# node's logger. A library's NullHandler: Python's last-resort handler no longer prints those lines to stderr.
logging.getLogger("foxglove").addHandler(logging.NullHandler())

_KINDS = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}
#: Bytes a message adds besides its data: the Message record's head (9 + 22) and its MessageIndex entry (16).
MESSAGE_OVERHEAD = 9 + 22 + 16
#: Bytes a chunk adds besides its records: its head (~61), its ChunkIndex in the summary (~70) and, per channel,
#: a MessageIndex head (15) and the ChunkIndex's entry (10).
_PER_CHUNK, _PER_CHUNK_CHANNEL = 136, 25
#: The summary's records besides the repeated schemas and channels and the chunk indexes (statistics, metadata
#: index, summary offsets, data end, footer, magic), with room to spare.
_SUMMARY_BASE = 1024


def create_exclusive(path: Path) -> BinaryIO:
    """Open a new file for writing; FileExistsError if ``path`` exists (never truncates anything)."""
    return open(path, "xb")


def is_locked(path: Path) -> bool:
    """Whether a process holds ``path`` open for writing under :class:`RecordingFile`'s lock (checked by
    trying the lock without waiting; a file that cannot be opened counts as locked: left alone)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        return False
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # releases the probe's lock with the descriptor
    return False


class _Stream:
    """The file as the SDK's writer uses it (``write``, ``seek``, ``flush``), keeping the first exception: the
    SDK only logs a failed write of a message's call."""

    __slots__ = ("error", "file")

    def __init__(self, file: BinaryIO) -> None:
        self.file = file
        self.error: Exception | None = None

    def write(self, data: bytes | bytearray) -> int:
        try:
            return self.file.write(data)
        except Exception as error:
            self.error = self.error or error
            raise

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        try:
            return self.file.seek(offset, whence)
        except Exception as error:
            self.error = self.error or error
            raise

    def flush(self) -> None:
        try:
            self.file.flush()
        except Exception as error:
            self.error = self.error or error
            raise


class RecordingFile:
    """One MCAP file: ``add_channel`` per topic, ``add_metadata``, ``write`` serialized messages, ``flush``,
    ``close``. ``error`` holds the first failure; nothing is written after it."""

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = 64 * 1024,
        compression: str = "zstd",
        opener: Callable[[Path], BinaryIO] = create_exclusive,
    ) -> None:
        """Create ``path`` (FileExistsError if it exists) and lock it; ``opener`` opens the stream (tests pass
        one that writes to a failing device)."""
        if compression not in COMPRESSIONS:  # before the file is opened: nothing to clean up
            raise InvalidParameterError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO = opener(self.path)
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            self.locked = True
        except (OSError, ValueError):  # a filesystem without flock (some NFS): ownership by the metadata alone
            self.locked = False
        self.chunk_size = chunk_size
        self.opened_at = time.monotonic()
        self.error: str | None = None
        self.closed = False
        self._stream = _Stream(self._file)
        # A context of its own: the file's channels reach this file only (a process may run several nodes).
        self._context = foxglove.Context()
        options = MCAPWriteOptions(
            profile=PROFILE,
            compression=_KINDS[compression],
            chunk_size=chunk_size,
            compression_threads=0,  # zstd on the calling thread: worker threads would add CPU, not save it
        )
        self._writer = foxglove.open_mcap(self._stream, context=self._context, writer_options=options)
        self._schemas: dict[str, foxglove.Schema] = {}
        self._channels: list[BaseChannel] = []
        self.counts: dict[int, int] = {}  # messages written per channel (over the run's files: see add_channel)
        self.message_bytes = 0  # bytes of the message records written
        self._definitions = 0  # bytes of the schema and channel records, which the summary repeats
        # The SDK writes a channel's record, and its schema's the first time, into the chunk of its first message:
        # until then they are bytes to come (channel → its record bytes; message type → its schema's bytes).
        self._unwritten: dict[int, tuple[int, str]] = {}
        self._unwritten_schemas: dict[str, int] = {}
        self._written_definitions = 0  # of them, those in the data section (written or in the chunk in progress)
        self._flushed_at = 0  # message_bytes + _written_definitions at the last flush: at most a chunk is pending
        self._flushed_messages = 0  # message_bytes at the last flush
        self._largest = 0
        self._flushes = 0
        self._flushed_once = False

    # -- what the file holds -------------------------------------------------------------------------------
    def size(self) -> int:
        """An upper bound of the file's size were it finished now: the bytes handed to the OS, the chunk in
        progress uncompressed, and the summary still to come."""
        try:
            written = self._file.tell()
        except (OSError, ValueError):
            written = 0
        # Every channel's records count as to come until a flush after its first message: a cap checked before a
        # channel's first message must have them in the bound already.
        records = self.message_bytes + self._definitions
        chunk = self.chunk_size + self._largest + MESSAGE_OVERHEAD + self._definitions  # a chunk's most
        pending = min(records - self._flushed_at, chunk)
        chunks = records // self.chunk_size + self._flushes + 1
        per_chunk = _PER_CHUNK + _PER_CHUNK_CHANNEL * len(self.counts)
        return written + pending + self._definitions + _SUMMARY_BASE + chunks * per_chunk

    def add_channel(self, topic: str, message_type: str, definition: str, *, count: int = 0) -> int:
        """A channel for ``topic`` carrying ``pkg/msg/Type`` whose full ``ros2msg`` text is ``definition``.
        Returns its id for :meth:`write`. ``count``: messages of the channel written before (earlier files of
        the run), where :attr:`counts` goes on."""
        channel = len(self._channels)
        try:
            schema = self._schemas.get(message_type)
            if schema is None:
                schema = foxglove.Schema(name=message_type, encoding=SCHEMA_ENCODING, data=definition.encode())
                self._schemas[message_type] = schema
                schema_bytes = 9 + 2 + 4 * 3 + len(message_type) + len(SCHEMA_ENCODING) + len(schema.data)
                self._definitions += schema_bytes
                self._unwritten_schemas[message_type] = schema_bytes
            # The Context's own constructor of a channel (what foxglove.Channel calls with a context): its log is
            # the Rust call itself; foxglove.Channel adds a Python frame a message (~1 µs) and keeps every channel
            # in a module-level registry for the life of the process, and with it each file's context.
            opened = self._context._create_channel(topic, message_encoding=MESSAGE_ENCODING, schema=schema)
            channel_bytes = 9 + 2 + 2 + 4 * 3 + len(topic.encode()) + len(MESSAGE_ENCODING)
            self._definitions += channel_bytes
            self._unwritten[channel] = (channel_bytes, message_type)
        except Exception as error:  # noqa: BLE001 - see write
            self._fail(error)
            return -1 - channel  # a placeholder: nothing more is written to a failed file
        self._channels.append(opened)
        self.counts[channel] = count
        return channel

    def add_metadata(self, values: dict[str, str], name: str = METADATA_NAME) -> None:
        self._guard(self._writer.write_metadata, name, values)

    def write(self, channel: int, data: bytes, log_time: int | None = None) -> None:
        """A serialized message received (or sent) at ``log_time`` ns (None: now)."""
        if self.closed:
            return
        self.counts[channel] += 1
        if channel in self._unwritten:  # its first message: its records go into this chunk with it
            record, message_type = self._unwritten.pop(channel)
            self._written_definitions += record + self._unwritten_schemas.pop(message_type, 0)
        size = len(data) + MESSAGE_OVERHEAD
        self.message_bytes += size
        if size > self._largest:
            self._largest = size
        try:
            self._channels[channel].log(data, time.time_ns() if log_time is None else log_time)
        except Exception as error:  # noqa: BLE001 - a half-written record: nothing more may go into the file
            self._fail(error)
            return
        if self._stream.error is not None:  # the SDK logged it and went on
            self._fail(self._stream.error)
        elif not self._flushed_once:  # a file readable from its first message on
            self.flush()

    def write_all(self, pending: collections.deque[tuple[str, bytes, int | None]], channels: dict[str, int]) -> None:
        """:meth:`write` each (topic key, data, log_time) of ``pending``, in order, removing them; ``channels``
        maps a key to its channel."""
        write = self.write
        while pending and not self.closed:
            key, data, log_time = pending.popleft()
            write(channels[key], data, log_time)
        pending.clear()  # after a failure: nothing more goes into the file

    def flush(self) -> None:
        """Close the current chunk and hand everything to the OS (not fsync: a SIGKILL keeps the page cache)."""
        if self.closed:
            return
        self._guard(self._writer.flush)
        if self.message_bytes > self._flushed_messages:  # a chunk closed (the SDK writes none without messages)
            self._flushed_once = True
            self._flushes += 1
            self._flushed_messages = self.message_bytes
            self._flushed_at = self.message_bytes + self._written_definitions

    def close(self) -> None:
        """Summary, index and footer; the file is then complete and unlocked. After a failure only the file
        is closed."""
        if self.closed:
            return
        self._guard(self._writer.close)
        if self._file.closed:  # finish failed: _fail closed the file
            return
        self.closed = True
        self._forget_channels()
        try:
            self._file.close()  # the lock goes with the descriptor
        except OSError as error:
            self.error = f"recording to {self.path} failed: {error}"

    def _guard(self, function: Callable[..., object], *args: object) -> None:
        try:
            function(*args)
        except Exception as error:  # noqa: BLE001 - see write
            self._fail(self._stream.error or error)  # the stream's own error says more than the SDK's wrapper
            return
        if self._stream.error is not None:
            self._fail(self._stream.error)

    def _fail(self, error: Exception) -> None:
        """Stop for good: keep the first reason, close the file so no handle leaks (pending bytes are lost)."""
        self.error = self.error or f"recording to {self.path} failed: {error!r}"
        if self.closed:
            return
        self.closed = True
        self._forget_channels()
        with contextlib.suppress(Exception):  # the SDK's writer is done: its close would write to a dead stream
            self._writer.close()
        with contextlib.suppress(OSError):  # the handle is closed even when the final flush raises (disk full)
            self._file.close()

    def _forget_channels(self) -> None:
        for channel in self._channels:
            with contextlib.suppress(Exception):
                channel.close()
