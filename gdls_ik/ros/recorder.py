"""A node's recording (docs/recording.md): the ROS side of :mod:`gdls_ik.recording`.

:class:`RunRecorder` is what a node holds. It names the topics (resolved names, message definitions as
rosbag2 writes them), subscribes raw to what it records beyond the node's own messages (``ee_pose``,
``/parameter_events``), logs through the node, and hands every message's bytes to the run's
:class:`~gdls_ik.recording.run.RunWriter` (files, splitting, cap, ownership, health) on the calling thread: the
cycle records its inputs and outputs after it has published (~2 µs a message: the writer is mcap-rust); its
owner flushes it every ``recording.flush_period`` (ik_node: a timer of the node's, :mod:`gdls_ik.ros.ik_recording`).
Data arrive already serialized (raw subscriptions, or the bytes the node publishes): recording costs no
(de)serialization.

**Why on the cycle's thread, not a thread of its own.** Python threads share one interpreter lock, so a writer
thread moves no work off the process, and handing each cycle's messages over and waking the thread added ~2 µs
a message (8.6–10.5 against 6.6–8.4 µs paced at 1 kHz, ``bench/recording_write.py``, one run). What a thread kept
out of the cycle — a chunk's compression (~0.2–0.6 ms per 64 KiB of messages, every ~100 cycles), a split's
summary — is behind the cycle's publish either way: the next cycle starts that much later.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable
from pathlib import Path

from rclpy.node import Node
from rclpy.subscription import Subscription

from gdls_ik.recording.format import REFUSED_TOPIC
from gdls_ik.recording.run import Health, RunWriter, TopicSpec
from gdls_ik.ros.msg_definitions import message_definition, starts_with_header, type_name


def topic_spec(topic: str, message_type: str) -> TopicSpec:
    """The recorded form of ``topic`` carrying ``pkg/msg/Type``."""
    return TopicSpec(topic, message_type, message_definition(message_type), starts_with_header(message_type))


class RunRecorder:
    """A node's recording: :meth:`record` and :meth:`record_all` write serialized bytes on the calling thread
    (never raise: a failure stops the recording); :attr:`health` is ``ok`` or ``failed: reason``, for the node's
    diagnostics; :attr:`note` the same in a word: the file being written, or ``failed: …``."""

    def __init__(self, node: Node, run: RunWriter) -> None:
        self.node = node
        self.run = run
        self.path = run.path
        self._lock = threading.Lock()  # one writer at a time, should a multi-threaded executor spin the node
        self.subscriptions: list[Subscription] = []  # the raw ones of the recorded-only topics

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
        logger = node.get_logger()
        logs: dict[str, Callable[[str], object]] = {"info": logger.info, "warning": logger.warning, "error": logger.error}

        def log(level: str, text: str) -> None:
            logs[level](text)

        subscribed: dict[str, tuple[str, type]] = {}
        specs: dict[str, TopicSpec] = {}
        for key, (topic, message_type) in {**topics, **(recorded_only or {})}.items():
            resolved = node.resolve_topic_name(topic) if key in (recorded_only or {}) else topic
            specs[key] = topic_spec(resolved, type_name(message_type))
            if key in (recorded_only or {}):
                subscribed[key] = (topic, message_type)
        try:
            run = RunWriter.start(
                folder,
                name,
                specs,
                {**metadata, "node": node.get_fully_qualified_name()},
                chunk_size=chunk_size,
                compression=compression,
                max_file_size=max_file_size,
                max_duration=max_duration,
                max_total_size=max_total_size,
                refused_topic=node.resolve_topic_name(REFUSED_TOPIC),
                log=log,
            )
        except OSError as error:
            return f"cannot open {folder / name}: {error!r}"
        if run.error is not None:
            return run.error
        recorder = cls(node, run)
        for key, (topic, message_type) in subscribed.items():
            recorder.subscriptions.append(node.create_subscription(message_type, topic, recorder._writes(key), depth, raw=True))
        return recorder

    @property
    def health(self) -> Health:
        return self.run.health

    @property
    def note(self) -> str:
        health = self.run.health
        return str(health) if not health.ok else str(self.run.files[-1] if self.run.files else self.path)

    @property
    def error(self) -> str | None:
        return self.run.error

    @property
    def files(self) -> list[Path]:
        return self.run.files

    @property
    def channels(self) -> dict[str, int]:
        """Topic key → its channel in the run (the key of :attr:`counts`; a file numbers its own channels)."""
        return self.run.channels

    @property
    def counts(self) -> dict[int, int]:
        """Messages written per channel, over every file of the run."""
        return self.run.counts

    @property
    def removed(self) -> list[Path]:
        return self.run.removed

    def add_topic(self, key: str, topic: str, message_type: type) -> None:
        """Record ``key`` on the resolved ``topic`` from now on, in the running run (a no-op if it is recorded)."""
        self.run.add_topic(key, topic_spec(topic, type_name(message_type)))

    def _writes(self, key: str) -> Callable[[bytes], None]:
        def record(data: bytes) -> None:
            self.record(key, data)

        return record

    def record(self, key: str, data: bytes, log_time: int | None = None) -> None:
        """Record one serialized message of topic ``key`` received (or sent) at ``log_time`` ns (default: now)."""
        with self._lock:
            try:
                self.run.record(key, data, log_time)
            except Exception as error:  # noqa: BLE001 - see _failed
                self._failed(error)

    def record_all(self, pending: collections.deque[tuple[str, bytes, int | None]]) -> None:
        """Record and remove every (topic key, serialized message, log_time ns or None: now) of ``pending``, in
        order: what a cycle received and sent, in one call."""
        with self._lock:
            try:
                self.run.record_all(pending)
            except Exception as error:  # noqa: BLE001 - see _failed
                pending.clear()
                self._failed(error)

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS; split the file when it is due."""
        with self._lock:
            try:
                self.run.flush()
            except Exception as error:  # noqa: BLE001 - see _failed
                self._failed(error)

    def close(self) -> None:
        """Finish the file (summary and footer); called once, on SIGINT/SIGTERM or the node's cleanup."""
        with self._lock:
            try:
                self.run.close()
            except Exception as error:  # noqa: BLE001 - see _failed
                self._failed(error)

    def _failed(self, error: Exception) -> None:
        """A failure the run did not catch itself (a bug, not the disk): the recording stops, said once, and the
        caller — a cycle, a subscription's callback, a timer — goes on, as it would beside a full disk."""
        self.run.fail(f"recording failed: {error!r}")
