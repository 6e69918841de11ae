"""MCAP recording of a run, as ``docs/recording.md`` specifies: profile ``ros2``, ``ros2msg`` schemas, CDR data.

Messages go into 64 KiB chunks (zstd) and ``flush`` (called every ``flush_period`` by the node) closes the
chunk in progress and hands it to the OS, so a SIGKILL loses at most one flush period; ``close`` writes the
summary and footer. Data arrive already serialized (raw subscriptions, or the bytes the node publishes), so
recording costs ~3 µs a message and no (de)serialization.

The writer never raises into a callback: an I/O error (disk full, folder removed) disables it and is
reported once through ``error``.
"""

from __future__ import annotations

import struct
import time
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import BinaryIO

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from gdls_ik.ros.msg_definitions import message_definition, starts_with_header

FORMAT_VERSION = "1"
METADATA_NAME = "gdls_ik"
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
_STAMP = struct.Struct("<iI")
_STAMP_BIG = struct.Struct(">iI")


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
    """The ``header.stamp`` (ns) at the start of a serialized stamped message; 0 if it cannot be read."""
    if len(data) < 12:
        return 0
    sec, nanosec = (_STAMP if data[1] == 1 else _STAMP_BIG).unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


class McapRecorder:
    """One MCAP file: ``add_channel`` per topic, ``write`` serialized messages, ``flush``, ``close``."""

    def __init__(self, path: str | Path, *, chunk_size: int = 64 * 1024, compression: str = "zstd") -> None:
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
        """A serialized message received (or sent) at ``log_time`` ns; publish_time = header stamp if any."""
        if self.closed:
            return
        if log_time is None:
            log_time = time.time_ns()
        publish_time = header_stamp_ns(data) if self._stamped[channel] else 0
        count = self.counts[channel] = self.counts[channel] + 1
        try:  # inline rather than through _guard: this runs for every message
            self._writer.add_message(channel, log_time, data, publish_time or log_time, count)
        except (OSError, ValueError) as error:
            self.error = f"recording to {self.path} failed: {error}"
            self.closed = True

    def flush(self) -> None:
        """Close the current chunk and hand everything to the OS (not fsync: a SIGKILL keeps the page cache)."""
        if not self.closed:
            self._guard(self._writer.flush)

    def close(self) -> None:
        """Summary, index and footer; the file is then complete."""
        if self.closed:
            return
        self._guard(self._writer.finish)
        self.closed = True
        try:
            self._file.close()
        except OSError as error:
            self.error = self.error or str(error)

    def _guard(self, function: object, *args: object) -> None:
        try:
            function(*args)  # type: ignore[operator]
        except (OSError, ValueError) as error:  # ValueError: write to a closed file
            self.error = f"recording to {self.path} failed: {error}"
            self.closed = True


def started_at() -> str:
    """Now, ISO-8601 UTC, for the metadata record."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")
