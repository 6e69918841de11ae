"""MCAP recording of a run, as ``docs/recording.md`` specifies: profile ``ros2``, ``ros2msg`` schemas, CDR data.

Messages go into 64 KiB chunks (zstd) and ``flush`` (called every ``flush_period`` by the node) closes the
chunk in progress and hands it to the OS, so a SIGKILL loses at most one flush period; ``close`` writes the
summary and footer. Data arrive already serialized (raw subscriptions, or the bytes the node publishes), so
recording costs ~3 µs a message and no (de)serialization.

The writer never raises into a callback: any failure of the MCAP writer (disk full, folder removed) stops the
recording, closes the file (readable up to its last complete chunk, like a killed run) and is reported once
through ``error``. ``publish_time`` is the header stamp only when it is a valid time (> 0, fits MCAP's uint64):
a sender's stamp is data, not something that may break the file.
"""

from __future__ import annotations

import contextlib
import struct
import time
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import BinaryIO

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from gdls_ik.exceptions import InvalidParameterError
from gdls_ik.ros.msg_definitions import message_definition, starts_with_header

FORMAT_VERSION = "1"
METADATA_NAME = "gdls_ik"
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
_STAMP = struct.Struct("<iI")
_STAMP_BIG = struct.Struct(">iI")
_UINT64_END = 1 << 64


def library_version() -> str:
    try:
        return metadata.version("gdls_ik")
    except metadata.PackageNotFoundError:
        return "unknown"


def recording_file_name(robot: str, method: str, when: datetime | None = None) -> str:
    """``<robot>_<method>_<UTC timestamp>.mcap``, e.g. ``irb2000_gdls_20261212T193000.123Z.mcap``."""
    when = when or datetime.now(timezone.utc)
    stamp = when.astimezone(timezone.utc).strftime("%Y%m%dT%H%M%S.%f")[:-3] + "Z"
    return f"{robot}_{method}_{stamp}.mcap"


def header_stamp_ns(data: bytes) -> int:
    """The ``header.stamp`` (ns) at the start of a serialized stamped message; 0 if it cannot be read.

    ``stamp.sec`` is signed: the result may be negative.
    """
    if len(data) < 12:
        return 0
    sec, nanosec = (_STAMP if data[1] == 1 else _STAMP_BIG).unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


class McapRecorder:
    """One MCAP file: ``add_channel`` per topic, ``write`` serialized messages, ``flush``, ``close``."""

    def __init__(self, path: str | Path, *, chunk_size: int = 64 * 1024, compression: str = "zstd") -> None:
        if compression not in COMPRESSION:  # before the file is opened: nothing to clean up
            raise InvalidParameterError(f"compression must be one of {', '.join(COMPRESSION)}, got {compression!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSION[compression])
        self._writer.start(profile=Profile.ROS2, library=f"gdls_ik {library_version()}")
        self._schemas: dict[str, int] = {}
        self._stamped: dict[int, bool] = {}
        self.counts: dict[int, int] = {}
        self.error: str | None = None
        self.closed = False

    def add_channel(self, topic: str, message_type: str) -> int:
        """A channel for ``topic`` carrying ``pkg/msg/Type``; returns its id for ``write``."""
        schema = self._schemas.get(message_type)
        if schema is None:
            schema = self._writer.register_schema(message_type, SchemaEncoding.ROS2, message_definition(message_type).encode())
            self._schemas[message_type] = schema
        channel = self._writer.register_channel(topic, MessageEncoding.CDR, schema)
        self._stamped[channel] = starts_with_header(message_type)
        self.counts[channel] = 0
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
            self._writer.add_message(channel, log_time, data, publish_time, count)
        except Exception as error:  # noqa: BLE001 - a half-written record: nothing more may go into the file
            self._fail(error)

    def flush(self) -> None:
        """Close the current chunk and hand everything to the OS (not fsync: a SIGKILL keeps the page cache)."""
        if not self.closed:
            self._guard(self._writer.flush)

    def close(self) -> None:
        """Summary, index and footer; the file is then complete. After a failure only the file is closed."""
        if self.closed:
            return
        self._guard(self._writer.finish)
        if self.closed:  # finish failed: _fail closed the file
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


def started_at() -> str:
    """Now, ISO-8601 UTC, for the metadata record."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")
