"""A recording as Python objects: what it is (:class:`RecordingInfo`, which the streaming review keeps too) and,
for small runs and tests, every message of it in memory (:func:`read_recording`, a :class:`Recording`; decoded on
request with ``mcap_ros2``). Read with the same checks as the review's pass (:class:`~gdls_ik.recording.scan.Scanner`).

The recorded robot model is metadata text here (:meth:`RecordingInfo.robot_model`); loading it is the
kinematics' job (``gdls_ik.load_robot(info.robot_model())``), so the file format imports nothing above it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from numpy.typing import NDArray

from gdls_ik.recording.opening import RecordingError
from gdls_ik.recording.runs import run_files
from gdls_ik.recording.scan import Damage, Scanner, channel_types, check_recording, damage_notes


@dataclass
class Topic:
    """One channel's messages in file order: receive and source times (ns) and the CDR bytes."""

    name: str
    type: str
    schema: Schema | None
    encoding: str
    log_times: list[int] = field(default_factory=list)
    publish_times: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)

    @property
    def count(self) -> int:
        return len(self.data)

    def times(self, origin_ns: int = 0) -> NDArray[np.float64]:
        """Receive times in seconds after ``origin_ns``, in file order (subtracted as integers: an epoch in
        float seconds resolves only ~0.2 µs)."""
        return (np.asarray(self.log_times, dtype=np.int64) - origin_ns).astype(float) * 1e-9


@dataclass
class RecordingInfo:
    """What a recording is, without its messages (what the streaming review keeps).

    Attributes:
        path: the file (or folder) asked for; ``files``: the run's files in order.
        profile, library: from the MCAP header.
        metadata: the ``gdls_ik`` metadata record's keys (empty if the file has none).
        complete: every file ends with a footer (a clean finish).
        origin_ns: the earliest receive time; every time the recording hands out is in seconds after it.
        problems: what went wrong while reading (a torn tail, a damaged chunk, undecodable messages).
        damage: the parts of the files that could not be used, with their time spans.
    """

    path: Path
    profile: str
    library: str
    metadata: dict[str, str]
    complete: bool
    origin_ns: int = 0
    problems: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)

    @property
    def truncated(self) -> bool:
        return not self.complete

    def robot_model(self) -> str:
        """The recorded robot model's text (metadata ``robot_model``: ``convention: chain`` YAML, for
        ``gdls_ik.load_robot``).

        Raises:
            RecordingError: the metadata has no robot_model.
        """
        text = self.metadata.get("robot_model", "")
        if not text:
            raise RecordingError(f"{self.path}: no robot_model in the metadata")
        return text

    def ik_parameters(self) -> dict[str, Any]:
        """The ik_node parameters in effect when the recording started (metadata ``ik_parameters``); empty if
        absent or not a mapping.

        Raises:
            RecordingError: the value is not YAML.
        """
        try:
            data = yaml.safe_load(self.metadata.get("ik_parameters", ""))
        except yaml.YAMLError as error:
            raise RecordingError(f"ik_parameters is not YAML: {error}") from None
        return data if isinstance(data, dict) else {}


@dataclass
class Recording(RecordingInfo):
    """Every message of a recording (see :func:`read_recording`); ``topics``: topic name → :class:`Topic`."""

    topics: dict[str, Topic] = field(default_factory=dict)
    _decoders: DecoderFactory = field(default_factory=DecoderFactory, repr=False)

    def find(self, message_type: str, suffix: str = "") -> Topic | None:
        """The first topic of ``message_type`` whose name ends with ``suffix`` (names are relative: namespaces)."""
        for topic in self.topics.values():
            if topic.type == message_type and topic.name.endswith(suffix) and topic.count:
                return topic
        return None

    def messages(self, name: str) -> list[SimpleNamespace]:
        """The decoded messages of the topic called ``name``, in time order (see :meth:`decode`).

        Raises:
            KeyError: no such topic.
        """
        return self.decode(self.topics[name])[0]

    def decode(self, topic: Topic) -> tuple[list[SimpleNamespace], NDArray[np.float64]]:
        """The decoded messages of ``topic`` and their receive times (s), in time order; undecodable ones are
        skipped and noted."""
        decoder = self._decoders.decoder_for(topic.encoding, topic.schema) if topic.schema else None
        if decoder is None:
            self.problems.append(f"{topic.name}: no decoder for encoding {topic.encoding!r}")
            return [], np.zeros(0)
        messages: list[Any] = []
        keep: list[int] = []
        failed = 0
        for i, data in enumerate(topic.data):
            try:
                messages.append(decoder(data))
                keep.append(i)
            except Exception:  # noqa: BLE001 - the vendored CDR parser raises anything on bad bytes
                failed += 1
        if failed:
            self.problems.append(f"{topic.name}: {failed} undecodable message(s) skipped")
        times = topic.times(self.origin_ns)[keep]
        order = np.argsort(times, kind="stable")  # file order is arrival order, almost always sorted already
        return [messages[i] for i in order], times[order]


def read_recording(path: str | Path) -> Recording:
    """Every message of the run ``path`` names (a file of it, or its folder), in one pass; for small runs —
    the review streams (:mod:`gdls_ik.review`).

    Raises:
        RecordingError: unreadable, not a regular file, not MCAP, nothing readable, or not a gdls_ik recording.
    """
    path = Path(path)
    files = run_files(path)
    scanner = Scanner(files)
    by_channel: dict[int, Topic] = {}
    for block in scanner.blocks():
        for i in range(len(block)):
            channel_id = int(block.channel[i])
            topic = by_channel.get(channel_id)
            if topic is None:
                channel = scanner.channels.get(channel_id)
                if channel is None:  # its file lost the channel's record: the scan's problems count it
                    continue
                schema = scanner.schemas.get(channel.schema_id)
                name = schema.name if schema else ""
                topic = by_channel[channel_id] = Topic(channel.topic, name, schema, channel.message_encoding)
            topic.log_times.append(int(block.log_time[i]))
            topic.publish_times.append(int(block.publish_time[i]))
            topic.data.append(block.message(i))
    for channel_id, channel in scanner.channels.items():  # channels without messages are topics too
        if channel_id not in by_channel:
            schema = scanner.schemas.get(channel.schema_id)
            by_channel[channel_id] = Topic(channel.topic, schema.name if schema else "", schema, channel.message_encoding)
    check_recording(scanner, path, channel_types(scanner), any(t.count for t in by_channel.values()))
    assert scanner.header is not None
    topics: dict[str, Topic] = {}
    for channel_id in sorted(by_channel):
        topics.setdefault(by_channel[channel_id].name, by_channel[channel_id])
    origin = min(min(t.log_times) for t in topics.values() if t.count)
    problems = [*damage_notes(scanner.damage, origin), *scanner.problems]
    return Recording(
        path,
        scanner.header.profile,
        scanner.header.library,
        scanner.metadata,
        scanner.complete,
        origin,
        problems,
        scanner.files,  # a duplicate of another file of the run is not one of them
        scanner.damage,
        topics,
    )
