"""The recording of a node's run, as ``docs/recording.md`` specifies (format: :mod:`gdls_ik.recording.format`).

:class:`RunRecorder` is what a node holds: one MCAP file, a channel per topic, the metadata record, the
subscriptions it records beyond the node's own (``ee_pose``, ``/parameter_events``), the flush timer, and
stop-on-error — the node only hands it bytes. :class:`McapWriter` is the file underneath.

Messages go into 64 KiB chunks (zstd) and ``flush`` (every ``flush_period``) closes the chunk in progress and
hands it to the OS, so a SIGKILL loses at most one flush period; ``close`` writes the summary and footer.
Data arrive already serialized (raw subscriptions, or the bytes the node publishes) and the file is written by
:class:`gdls_ik.recording.writer.ChunkedWriter`, so recording costs no (de)serialization, and a cycle's messages
go into the chunk in one C call (:meth:`McapWriter.write_all`, ~0.2 µs a message; ~1.5 µs through Python).

A run never overwrites a file and never grows without bound: the first file is created exclusively (a name
in use — an earlier run, another node with the same ``recording.file``, two nodes starting in the same
millisecond — makes the run ``<stem>-1``, ``<stem>-2``, …); the run goes on in ``<stem>_0001.mcap``,
``<stem>_0002.mcap``, … once a file reaches ``max_file_size`` bytes or spans ``max_duration`` seconds, each file
complete on its own (header, schemas, channels, metadata, summary); with ``max_total_size`` the ``.mcap`` files
of the folder are kept under that total by removing this node's oldest files (each removal logged). The mcap
writer keeps an index entry per chunk until the file is finished, serialized (~100 bytes each), and splitting
bounds how many there are, so a node's memory stays flat however long it records.

The writer never raises into a callback: any failure of the MCAP writer (disk full, folder removed) stops the
recording, closes the file (readable up to its last complete chunk, like a killed run) and is reported once
through ``error``. ``publish_time`` is the header stamp only when it is a valid time (> 0, fits MCAP's uint64):
a sender's stamp is data, not something that may break the file.
"""

from __future__ import annotations

import collections
import contextlib
import glob
import os
import struct
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import BinaryIO

from rclpy.node import Node

from gdls_ik.exceptions import InvalidParameterError
from gdls_ik.recording.format import (
    COMPRESSIONS,
    EXTENSION,
    FORMAT_VERSION,
    MESSAGE_ENCODING,
    METADATA_NAME,
    PROFILE,
    SCHEMA_ENCODING,
    split_file_name,
)
from gdls_ik.recording.reader import read_metadata
from gdls_ik.recording.writer import ChunkedWriter
from gdls_ik.ros.msg_definitions import message_definition, starts_with_header, type_name

_STAMP = struct.Struct("<iI")
_STAMP_BIG = struct.Struct(">iI")
_UINT64_END = 1 << 64


#: How often (in messages) the recorder looks at the file's size and age between flushes.
_CHECK_EVERY = 256


def create_exclusive(path: Path) -> BinaryIO:
    """Open a new file for writing; FileExistsError if ``path`` exists (never truncates anything)."""
    return open(path, "xb")


def library_version() -> str:
    try:
        return metadata.version("gdls_ik")
    except metadata.PackageNotFoundError:
        return "unknown"


def header_stamp_ns(data: bytes) -> int:
    """The ``header.stamp`` (ns) at the start of a serialized stamped message; 0 if it cannot be read.

    ``stamp.sec`` is signed: the result may be negative.
    """
    if len(data) < 12:
        return 0
    sec, nanosec = (_STAMP if data[1] == 1 else _STAMP_BIG).unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


class McapWriter:
    """One MCAP file: ``add_channel`` per topic, ``write`` serialized messages, ``flush``, ``close``."""

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = 64 * 1024,
        compression: str = "zstd",
        opener: Callable[[Path], BinaryIO] = create_exclusive,
    ) -> None:
        """Create ``path`` (FileExistsError if it exists: a recording never overwrites a file); ``opener``
        opens the stream (tests pass one that writes to a failing device)."""
        if compression not in COMPRESSIONS:  # before the file is opened: nothing to clean up
            raise InvalidParameterError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO = opener(self.path)
        self._writer = ChunkedWriter(self._file, chunk_size=chunk_size, compression=compression)
        self.opened_at = time.monotonic()
        self._guard(self._writer.start, PROFILE, f"gdls_ik {library_version()}")
        self._schemas: dict[str, int] = {}
        self._stamped: dict[int, bool] = {}
        self.counts: dict[int, int] = {}
        self.error: str | None = None
        self.closed = False

    def size(self) -> int:
        """Bytes handed to the file so far (the chunk in progress not included)."""
        return self._writer.written

    def add_channel(self, topic: str, message_type: str, count: int = 0) -> int:
        """A channel for ``topic`` carrying ``pkg/msg/Type``; returns its id for ``write``. ``count``: messages
        of the channel written before (earlier files of the run): sequence numbers go on from there."""
        try:  # both are written to the file at once: a full disk shows here
            schema = self._schemas.get(message_type)
            if schema is None:
                schema = self._writer.register_schema(message_type, SCHEMA_ENCODING, message_definition(message_type).encode())
                self._schemas[message_type] = schema
            channel = self._writer.register_channel(topic, MESSAGE_ENCODING, schema)
        except Exception as error:  # noqa: BLE001 - see write
            self._fail(error)
            channel = -1 - len(self.counts)  # a placeholder: nothing more is written to a failed file
        self._stamped[channel] = starts_with_header(message_type)
        self.counts[channel] = count
        return channel

    def add_metadata(self, values: dict[str, str], name: str = METADATA_NAME) -> None:
        self._guard(self._writer.add_metadata, name, values)

    def write(self, channel: int, data: bytes, log_time: int | None = None) -> None:
        """A serialized message received (or sent) at ``log_time`` ns; publish_time = header stamp if valid."""
        if self.closed:
            return
        if log_time is None:
            log_time = time.time_ns()
        publish_time = header_stamp_ns(data) if self._stamped[channel] else 0
        if not 0 < publish_time < _UINT64_END:  # no stamp, or one MCAP cannot store (e.g. stamp.sec = -1)
            publish_time = log_time
        count = self.counts[channel] = self.counts[channel] + 1
        try:  # inline rather than through _guard: this runs for every message
            self._writer.add_message(channel, log_time, data, publish_time, count & 0xFFFF_FFFF)  # MCAP's u32
        except Exception as error:  # noqa: BLE001 - a half-written record: nothing more may go into the file
            self._fail(error)

    def write_all(self, pending: collections.deque[tuple[str, bytes, int | None]], channels: dict[str, int]) -> None:
        """:meth:`write` each (topic key, data, log_time) of ``pending``, in order, removing them; ``channels``
        maps a key to its channel. The compiled path writes the run of messages it takes in one call (~0.2 µs a
        message, against ~1.5 µs through write); the others go through write, whose result is the same."""
        if self.closed:
            pending.clear()
            return
        stamped, counts, add_batch = self._stamped, self.counts, self._writer.add_batch
        while pending:
            try:
                written = add_batch(pending, channels, stamped, counts)
            except Exception as error:  # noqa: BLE001 - see write (a full disk when the chunk closes)
                self._fail(error)
                written = 0
            if not written:
                key, data, log_time = pending.popleft()
                self.write(channels[key], data, log_time)
            if self.error is not None:  # failed: nothing more goes into the file
                pending.clear()

    def flush(self) -> None:
        """Close the current chunk and hand everything to the OS (not fsync: a SIGKILL keeps the page cache)."""
        if not self.closed:
            self._guard(self._writer.flush)

    def close(self) -> None:
        """Summary, index and footer; the file is then complete. After a failure only the file is closed."""
        if self.closed:
            return
        self._guard(self._writer.finish)
        if self._file.closed:  # finish failed: _fail closed the file
            return
        self.closed = True
        try:
            self._file.close()
        except OSError as error:
            self.error = f"recording to {self.path} failed: {error}"

    def _guard(self, function: object, *args: object) -> None:
        try:
            function(*args)  # type: ignore[operator]
        except Exception as error:  # noqa: BLE001 - see write
            self._fail(error)

    def _fail(self, error: Exception) -> None:
        """Stop for good: keep the first reason, close the file so no handle leaks (pending bytes are lost)."""
        self.error = self.error or f"recording to {self.path} failed: {error!r}"
        self.closed = True
        with contextlib.suppress(OSError):  # the handle is closed even when the final flush raises (disk full)
            self._file.close()


def _run_in_use(folder: Path, run: str) -> bool:
    """Whether any file of a run called ``run`` is in ``folder`` (its first file or a later one)."""
    if (folder / split_file_name(run, 0)).exists():
        return True
    return bool(glob.glob(glob.escape(str(folder / run)) + "_[0-9][0-9][0-9][0-9]*" + EXTENSION))


def claim_run(folder: Path, name: str, create: Callable[[Path], McapWriter]) -> tuple[str, McapWriter]:
    """A run name no file in ``folder`` uses — ``name``'s stem, else ``<stem>-1``, ``<stem>-2``, … — and its
    first file, created exclusively (two nodes racing for one name both end up with a file of their own)."""
    stem = name[: -len(EXTENSION)] if name.endswith(EXTENSION) else name
    for k in range(10_000):
        run = stem if k == 0 else f"{stem}-{k}"
        if _run_in_use(folder, run):
            continue
        try:
            return run, create(folder / split_file_name(run, 0))
        except FileExistsError:  # created between the check and the open: someone else's now
            continue
    raise FileExistsError(f"no free name for {stem} in {folder}")


class RunRecorder:
    """A node's recording: ``channels`` maps a topic key to its channel; :meth:`record` takes serialized bytes.

    One run, one or more files (``files``; ``path`` is the first): a new file starts once the current one
    holds ``max_file_size`` bytes or spans ``max_duration`` s (0: never), and ``max_total_size`` (0: none)
    caps the folder's ``.mcap`` files by removing this node's oldest ones. Never raises into the node: the
    first failure (disk full, folder removed) stops the recording, closes the file (readable up to its last
    complete chunk) and is logged once; ``note`` then says so in diagnostics.
    """

    def __init__(
        self,
        node: Node,
        writer: McapWriter,
        flush_period: float,
        *,
        run: str = "",
        new_writer: Callable[[Path], McapWriter] | None = None,
        max_file_size: int = 0,
        max_duration: float = 0.0,
        max_total_size: int = 0,
    ) -> None:
        self.node = node
        self.writer: McapWriter | None = writer
        self.path = writer.path
        self.folder = writer.path.parent
        self.run = run or writer.path.stem
        self.files: list[Path] = [writer.path]
        self.channels: dict[str, int] = {}
        self.note = str(writer.path)
        self.removed: list[Path] = []
        self._new_writer = new_writer
        self._types: dict[str, tuple[str, str]] = {}  # key -> (topic, pkg/msg/Type), to open the next file
        self._metadata: dict[str, str] = {}
        # With a cap the current file may be at most a quarter of it, so the cap can always be kept.
        limit = max_total_size // 4 if max_total_size > 0 else 0
        self.max_file_size = min(v for v in (max_file_size, limit) if v > 0) if (max_file_size > 0 or limit > 0) else 0
        self.max_duration = max_duration
        self.max_total_size = max_total_size
        self._writes_since_check = 0
        self._mine: dict[str, bool] = {}
        self._cap_warned = False
        self._flush_timer = node.create_timer(flush_period, self.flush)

    @classmethod
    def start(
        cls,
        node: Node,
        folder: Path,
        name: str,
        topics: dict[str, tuple[str, type]],
        metadata: dict[str, str],
        *,
        chunk_size: int,
        compression: str,
        flush_period: float,
        max_file_size: int = 0,
        max_duration: float = 0.0,
        max_total_size: int = 0,
        recorded_only: dict[str, tuple[str, type]] | None = None,
        depth: int = 10,
    ) -> RunRecorder | str:
        """Start a run called ``name`` (a file name; a suffix is added if it is in use) in ``folder`` and record
        ``topics`` (key → (resolved topic, message class)), which the node writes itself, and ``recorded_only``
        (key → (topic, class)), which the recorder subscribes to raw. Returns the recorder, or why it could not
        start (the node keeps controlling without one)."""

        def new_writer(path: Path) -> McapWriter:
            return McapWriter(path, chunk_size=chunk_size, compression=compression)

        try:
            folder.mkdir(parents=True, exist_ok=True)
            run, writer = claim_run(folder, name, new_writer)
        except OSError as error:
            return f"cannot open {folder / name}: {error!r}"
        recorder = cls(
            node,
            writer,
            flush_period,
            run=run,
            new_writer=new_writer,
            max_file_size=max_file_size,
            max_duration=max_duration,
            max_total_size=max_total_size,
        )
        for key, (topic, message_type) in (recorded_only or {}).items():
            subscription = node.create_subscription(message_type, topic, recorder._writes(key), depth, raw=True)
            topics = {**topics, key: (subscription.topic_name, message_type)}
        recorder._types = {key: (topic, type_name(message_type)) for key, (topic, message_type) in topics.items()}
        recorder._metadata = {
            "format_version": FORMAT_VERSION,
            **metadata,
            "node": node.get_fully_qualified_name(),
            "run": run,
        }
        recorder._begin(writer, 0)
        if writer.error:
            reason = writer.error
            recorder.stop()
            return reason
        recorder._enforce_cap()
        return recorder

    def _begin(self, writer: McapWriter, index: int) -> None:
        """Channels (same ids in every file, sequence numbers going on), the metadata, a first flush."""
        previous = self.writer.counts if self.writer is not None and self.writer is not writer else {}
        writer.add_metadata({**self._metadata, "split_index": str(index)})  # first: read_metadata stops soon
        for key, (topic, message_type) in self._types.items():
            channel = writer.add_channel(topic, message_type)
            writer.counts[channel] = previous.get(channel, 0)
            self.channels[key] = channel
        writer.flush()

    @property
    def error(self) -> str | None:
        return self.writer.error if self.writer is not None else None

    @property
    def counts(self) -> dict[int, int]:
        """Messages written per channel, over every file of the run."""
        return self.writer.counts if self.writer is not None else {}

    def _writes(self, key: str) -> Callable[[bytes], None]:
        def record(data: bytes) -> None:
            self.record(key, data)

        return record

    def record(self, key: str, data: bytes, log_time: int | None = None) -> None:
        """Write one serialized message of topic ``key`` received (or sent) at ``log_time`` ns (default: now)."""
        writer = self.writer
        if writer is not None:
            writer.write(self.channels[key], data, log_time)  # never raises: a failure sets writer.error
            self._written(writer, 1)

    def record_all(self, pending: collections.deque[tuple[str, bytes, int | None]]) -> None:
        """Write and remove every (topic key, serialized message, log_time ns or None: now) of ``pending``, in
        order: what a cycle received and sent, in one call (a Python frame less per message at 1 kHz)."""
        writer = self.writer
        if writer is None:
            pending.clear()
            return
        count = len(pending)
        writer.write_all(pending, self.channels)  # never raises: a failure sets writer.error, and closes it
        self._written(writer, count)

    def _written(self, writer: McapWriter, count: int) -> None:
        """After ``count`` writes: stop on a failure, else split the file when it is due (looked at every
        :data:`_CHECK_EVERY` messages)."""
        if writer.error:
            self._failed()
            return
        self._writes_since_check += count
        if self._writes_since_check >= _CHECK_EVERY:
            self._writes_since_check = 0
            self._maybe_split()

    def flush(self) -> None:
        writer = self.writer
        if writer is not None:
            writer.flush()
            if writer.error:
                self._failed()
                return
            self._maybe_split()

    def _due(self, writer: McapWriter) -> str:
        """Why the current file is full ('' if it is not)."""
        if self.max_file_size and writer.size() >= self.max_file_size:
            return f"{writer.size() / 1e6:.1f} MB"
        if self.max_duration and time.monotonic() - writer.opened_at >= self.max_duration:
            return f"{time.monotonic() - writer.opened_at:.0f} s"
        return ""

    def _maybe_split(self) -> None:
        writer = self.writer
        if writer is None or self._new_writer is None or not (reason := self._due(writer)):
            return
        writer.close()
        if writer.error:
            self._failed()
            return
        index = len(self.files)
        try:
            while True:  # skip an index someone else took (never overwrite)
                try:
                    following = self._new_writer(self.folder / split_file_name(self.run, index))
                    break
                except FileExistsError:
                    index += 1
        except OSError as error:
            self.writer = None
            self._flush_timer.cancel()
            self.note = f"failed: cannot open the next file of {self.path}: {error!r}"
            self.node.get_logger().error(f"recording stopped: cannot open the next file of {self.run}: {error!r}")
            return
        self._begin(following, index)
        self.writer = following
        self.files.append(following.path)
        self.note = str(following.path)
        self.node.get_logger().info(f"recording continues in {following.path} ({writer.path.name} reached {reason})")
        if following.error:
            self._failed()
            return
        self._enforce_cap()

    def _is_mine(self, path: Path) -> bool:
        """Whether ``path`` is a recording by a node of this one's name (its metadata says so)."""
        if path in self.files:
            return True
        known = self._mine.get(path.name)
        if known is None:
            known = self._mine[path.name] = read_metadata(path).get("node") == self._metadata.get("node")
        return known

    def _enforce_cap(self) -> None:
        """Remove this node's oldest ``.mcap`` files (never the one being written) until the folder's ``.mcap``
        files total at most ``max_total_size``; each removal is logged."""
        if not self.max_total_size or self.writer is None:
            return
        files: list[tuple[int, Path, int]] = []
        try:
            with os.scandir(self.folder) as entries:
                for entry in entries:
                    if entry.name.endswith(EXTENSION) and entry.is_file(follow_symlinks=False):
                        stat = entry.stat(follow_symlinks=False)
                        files.append((stat.st_mtime_ns, Path(entry.path), stat.st_size))
        except OSError:
            return
        total = sum(size for _, _, size in files)
        for _, path, size in sorted(files):
            if total <= self.max_total_size:
                break
            if path == self.writer.path or not self._is_mine(path):
                continue
            try:
                path.unlink()
            except OSError as error:
                self.node.get_logger().warning(f"recording: could not remove {path}: {error}")
                continue
            total -= size
            self.removed.append(path)
            self._mine.pop(path.name, None)
            self.node.get_logger().info(
                f"recording: removed {path} ({size / 1e6:.1f} MB) to keep {self.folder} under "
                f"recording.max_total_size ({self.max_total_size / 1e6:.0f} MB)"
            )
        if total > self.max_total_size and not self._cap_warned:
            self._cap_warned = True
            self.node.get_logger().warning(
                f"recording: {self.folder} holds {total / 1e6:.0f} MB of .mcap files, above recording.max_total_size "
                f"({self.max_total_size / 1e6:.0f} MB), in files that are not this node's: those are left alone"
            )

    def _failed(self) -> None:
        """After a writer failure: say so once, close the file (the writer did), keep the node running."""
        writer = self.writer
        self.stop()
        if writer is not None:
            stopped = f"{writer.error}; recording stopped, {writer.path} is incomplete (readable up to its tear)"
            self.node.get_logger().error(stopped)

    def stop(self) -> None:
        """Close the file without a word (a failure was reported already, or nothing was written)."""
        writer, self.writer = self.writer, None
        self._flush_timer.cancel()
        if writer is not None:
            writer.close()
            if writer.error:
                self.note = f"failed: {writer.path}"

    def close(self) -> None:
        """Finish the file (summary and footer) and say how it ended; called once, on SIGINT/SIGTERM."""
        writer = self.writer
        if writer is None:
            return
        self.stop()
        if writer.error:
            self.node.get_logger().error(f"{writer.error}; {writer.path} is incomplete (readable up to its tear)")
        else:
            more = f" (and {len(self.files) - 1} more file(s), last {writer.path.name})" if len(self.files) > 1 else ""
            self.node.get_logger().info(f"recording finished: {self.path}{more}")
