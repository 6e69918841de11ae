"""A recorded run: one or more files (:class:`~gdls_ik.recording.file_writer.RecordingFile`), split by size and
age, kept under the folder's cap, and owned by the process that writes them (docs/recording.md). ROS-free: the
node's adapter (:mod:`gdls_ik.ros.recorder`) hands it bytes.

- **Never overwritten.** The first file is created exclusively; a name in use makes the run ``<stem>-1``,
  ``<stem>-2``, … (:func:`claim_run`). The run goes on in ``<stem>_0001.mcap``, … once a file's size bound
  reaches ``max_file_size`` or it spans ``max_duration`` s; each file is complete on its own.
- **Owned.** A file is this run's while this process writes it (locked:
  :func:`~gdls_ik.recording.file_writer.is_locked`) and after (it is in :attr:`RunWriter.files`, and its inode
  is the one this run closed). The cap removes
  only such files of this run, never a locked file, another run's or a foreign one. On a filesystem without
  ``flock`` (some NFS mounts) no lock can show that a file is no longer written: the cap then removes
  nothing, and says so — a warning when the run starts, and the reason when it stops at the cap.
- **The cap, at every moment.** With ``max_total_size`` the folder's ``.mcap`` bytes — every file as found on
  disk, this run's growing file counted by its bound (:meth:`RecordingFile.size`: written, the chunk in
  progress, the summary to come) — stay ≤ the cap: each message spends a byte budget (a quarter of the room
  left), and when it is spent the folder is looked at again (several processes writing into one folder see
  each other's files only as they are on disk, so together they can go over by about a chunk and a summary
  a writer: docs/recording.md); room is made by removing this run's oldest finished files, a file is split at
  ``max_total_size / 4`` at most so there are some, and when other runs' files leave no room the recording
  stops (health ``failed``) rather than go over.
- **Bounded messages.** A message larger than ``max_message_size`` (64 KiB: what ik_node decodes, the
  largest JointState it takes) is recorded as a summary on ``refused_topic`` (a node's
  :data:`~gdls_ik.recording.format.REFUSED_TOPIC`; ``std_msgs/msg/String`` holding JSON: topic, size,
  receive time, header stamp, why), never whole: a flood of huge messages cannot push the run's history out
  of the cap.
- **Topics added as the run goes.** :meth:`RunWriter.add_topic` (from any thread) gives a topic a channel in
  the running file, registered by the writing thread before its next message, and in every later file (a
  node that switches its command interface records the new command topic from then on).
- **Health.** Never raises into the caller once started: the first failure (disk full, folder removed, cap
  reached) stops the recording, closes the file (readable up to its last complete chunk) and is logged once;
  :attr:`RunWriter.health` then says ``failed: <reason>``.
"""

from __future__ import annotations

import collections.abc
import glob
import json
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from gdls_ik.messages.cdr import encode_string, header_stamp_ns
from gdls_ik.recording.file_writer import MESSAGE_OVERHEAD, RecordingFile, is_locked
from gdls_ik.recording.format import EXTENSION, FORMAT_VERSION, REFUSED_TYPE, split_file_name

#: The largest message recorded whole (bytes); a larger one is recorded as a summary.
MAX_MESSAGE_BYTES = 64 * 1024
#: Bytes the cap keeps free beyond the files' bounds: a chunk's compression overhead (its bound counts it
#: uncompressed), and to spare.
CAP_RESERVE = 4096
#: The topic key of the refused-message summaries.
REFUSED_KEY = "recording_refused"
#: The ``std_msgs/msg/String`` definition (the refused-message summaries' schema).
STRING_DEFINITION = "string data\n"

Log = Callable[[str, str], None]  # (level: "info" | "warning" | "error", text)


def _no_log(level: str, text: str) -> None:
    del level, text


@dataclass(frozen=True)
class TopicSpec:
    """A recorded topic: its resolved name, ``pkg/msg/Type``, the full ``ros2msg`` definition, and whether its
    messages start with a ``std_msgs/Header`` (a refused message's summary says its stamp)."""

    topic: str
    message_type: str
    definition: str
    stamped: bool = False


@dataclass(frozen=True)
class Health:
    """The recording's state for monitors: ``ok``, or ``failed`` with the reason (nothing is recorded any more)."""

    ok: bool
    reason: str = ""

    def __str__(self) -> str:
        return f"failed: {self.reason}" if not self.ok else "ok"


def _run_in_use(folder: Path, run: str) -> bool:
    """Whether any file of a run called ``run`` is in ``folder`` (its first file or a later one)."""
    if (folder / split_file_name(run, 0)).exists():
        return True
    return bool(glob.glob(glob.escape(str(folder / run)) + "_[0-9][0-9][0-9][0-9]*" + EXTENSION))


def claim_run(folder: Path, name: str, create: Callable[[Path], RecordingFile]) -> tuple[str, RecordingFile]:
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


@dataclass(frozen=True)
class RunLimits:
    """A run's bounds (0: none): a file's bytes and seconds, the folder's ``.mcap`` bytes, a message recorded whole."""

    max_file_size: int = 0
    max_duration: float = 0.0
    max_total_size: int = 0
    max_message_size: int = MAX_MESSAGE_BYTES


class RunWriter:
    """A run's recording: :meth:`record` takes a topic key's serialized bytes; ``files`` are the run's files
    in order (``path`` the first), :attr:`health` its state. Start one with :meth:`start`."""

    def __init__(
        self,
        writer: RecordingFile,
        topics: dict[str, TopicSpec],
        metadata: dict[str, str],
        *,
        run: str,
        new_file: Callable[[Path], RecordingFile],
        limits: RunLimits,
        refused_topic: str,
        log: Log,
    ) -> None:
        self.writer: RecordingFile | None = writer
        self.path = writer.path
        self.folder = writer.path.parent
        self.run = run
        self.files: list[Path] = [writer.path]
        self.removed: list[Path] = []
        self.channels: dict[str, int] = {}
        self.note = str(writer.path)
        self._failure = ""
        self._new_file = new_file
        self._topics = dict(topics)
        self._adding = threading.Lock()  # the node's thread and the writer's (a refused message) may both add
        self._refused_spec = TopicSpec(refused_topic, REFUSED_TYPE, STRING_DEFINITION)  # a channel once needed
        self._metadata = {"format_version": FORMAT_VERSION, **metadata, "run": run}
        self._closed_inodes: dict[Path, tuple[int, int]] = {}
        # With a cap a file is at most a quarter of it: there are finished files of this run to make room with.
        limit = limits.max_total_size // 4 if limits.max_total_size > 0 else 0
        sizes = [v for v in (limits.max_file_size, limit) if v > 0]
        self.max_file_size = min(sizes) if sizes else 0
        self.max_duration = limits.max_duration
        self.max_total_size = limits.max_total_size
        self.max_message_size = limits.max_message_size
        self._log = log
        self._budget = 0  # bytes the current file may grow before the folder is looked at again
        self._cap_warned = False
        self._locks_work = writer.locked  # False: the folder's filesystem has no flock

    @classmethod
    def start(
        cls,
        folder: Path,
        name: str,
        topics: dict[str, TopicSpec],
        metadata: dict[str, str],
        *,
        chunk_size: int = 64 * 1024,
        compression: str = "zstd",
        max_file_size: int = 0,
        max_duration: float = 0.0,
        max_total_size: int = 0,
        max_message_size: int = MAX_MESSAGE_BYTES,
        refused_topic: str = "/recording_refused",
        log: Log = _no_log,
    ) -> RunWriter:
        """A run called ``name`` (a file name; a suffix is added if it is in use) in ``folder`` recording
        ``topics`` (key → spec), with the ``gdls_ik`` metadata record ``metadata``.

        Raises:
            OSError: the folder or the first file cannot be created.
            InvalidParameterError: an unknown compression.
        """

        def new_file(path: Path) -> RecordingFile:
            return RecordingFile(path, chunk_size=chunk_size, compression=compression)

        folder.mkdir(parents=True, exist_ok=True)
        run, writer = claim_run(folder, name, new_file)
        limits = RunLimits(max_file_size, max_duration, max_total_size, max_message_size)
        recorder = cls(writer, topics, metadata, run=run, new_file=new_file, limits=limits, refused_topic=refused_topic, log=log)
        recorder._begin(writer, 0)
        if not writer.locked and max_total_size:
            log("warning", f"recording: {recorder._no_flock()}; the cap can only stop the recording, never make room")
        if writer.error is None:
            recorder._make_room()
        if writer.error is not None:
            recorder.fail(writer.error)
        return recorder

    # -- state ---------------------------------------------------------------------------------------------
    @property
    def health(self) -> Health:
        return Health(not self._failure, self._failure)

    @property
    def error(self) -> str | None:
        return self._failure or None

    @property
    def counts(self) -> dict[int, int]:
        """Messages written per channel, over every file of the run."""
        return dict(self.writer.counts) if self.writer is not None else {}

    # -- writing -------------------------------------------------------------------------------------------
    def _begin(self, writer: RecordingFile, index: int) -> None:
        """The metadata (first: a reader finds it right after the header), the channels (the same handles in
        every file, :attr:`counts` going on; the file writes a channel with its first message), a first flush."""
        previous = self.writer.counts if self.writer is not None and self.writer is not writer else {}
        writer.add_metadata({**self._metadata, "split_index": str(index)})
        for key, spec in self._topics.items():
            channel = writer.add_channel(spec.topic, spec.message_type, spec.definition)
            writer.counts[channel] = previous.get(channel, 0)
            self.channels[key] = channel
        writer.flush()

    def record(self, key: str, data: bytes, log_time: int | None = None) -> None:
        """Write one serialized message of topic ``key`` received (or sent) at ``log_time`` ns (default: now);
        one larger than ``max_message_size`` is recorded as its summary. Never raises."""
        writer = self.writer
        if writer is None:
            return
        if log_time is None:
            log_time = time.time_ns()
        if len(data) > self.max_message_size:
            data, key = self._refused(key, data, log_time), REFUSED_KEY
            self.add_topic(key, self._refused_spec)  # a channel once needed
        if len(self._topics) != len(self.channels):  # topics added since the last message
            self._register(writer)
        need = len(data) + MESSAGE_OVERHEAD
        self._budget -= need
        if self._budget < 0:  # before the write: the folder is never over the cap, not even by one message
            self._check(need)
            writer = self.writer
            if writer is None:
                return
        writer.write(self.channels[key], data, log_time)
        if writer.error is not None:
            self.fail(writer.error)

    def record_all(self, pending: collections.abc.MutableSequence[tuple[str, bytes, int | None]]) -> None:
        """:meth:`record` each (key, data, log_time) of ``pending``, in order, and empty it: what a cycle received
        and sent. The common message (recorded whole, within the budget, on a known channel) takes a short path;
        any other goes through :meth:`record`. Never raises."""
        writer = self.writer
        channels = self.channels
        limit = self.max_message_size
        for key, data, log_time in pending:
            budget = self._budget - len(data) - MESSAGE_OVERHEAD
            if writer is None or budget < 0 or len(data) > limit or log_time is None or key not in channels:
                self.record(key, data, log_time)  # new topics, a summary, the cap, a split, a failure
                writer = self.writer
                continue
            self._budget = budget
            writer.write(channels[key], data, log_time)
            if writer.error is not None:
                self.fail(writer.error)
                writer = None
        pending.clear()

    def add_topic(self, key: str, spec: TopicSpec) -> None:
        """Record ``key`` from now on (a no-op if it is recorded). Safe from another thread than the writer's:
        the topics are replaced, never changed in place, and the writing thread registers the new channel."""
        if key in self._topics:
            return
        with self._adding:
            if key not in self._topics:
                self._topics = {**self._topics, key: spec}

    def _register(self, writer: RecordingFile) -> None:
        """Channels for the topics added since the file began, in the order they were added (the same handles as
        :meth:`_begin` gives them in the run's later files)."""
        for key, spec in self._topics.items():
            if key not in self.channels:
                self.channels[key] = writer.add_channel(spec.topic, spec.message_type, spec.definition)
                self._budget = -1  # its records (a MarkerArray's schema is 9 kB): the folder looked at again first

    def _refused(self, key: str, data: bytes, log_time: int) -> bytes:
        spec = self._topics[key]
        stamp = header_stamp_ns(data) if spec.stamped else 0
        summary = {
            "topic": spec.topic,
            "type": spec.message_type,
            "bytes": len(data),
            "log_time": log_time,
            "stamp": stamp or None,
            "reason": f"larger than {self.max_message_size} bytes, the largest message recorded whole",
        }
        return encode_string(json.dumps(summary, separators=(",", ":")))

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS; split the file when it is due."""
        writer = self.writer
        if writer is None:
            return
        writer.flush()
        if writer.error is not None:
            self.fail(writer.error)
            return
        self._check()

    def close(self) -> None:
        """Finish the current file (summary and footer); the run is then complete."""
        writer, self.writer = self.writer, None
        if writer is None:
            return
        writer.close()
        if writer.error is not None:
            self._failure = self._failure or writer.error
            self.note = f"failed: {writer.error}"
            self._log("error", f"{writer.error}; {writer.path} is incomplete (readable up to its tear)")
            return
        more = f" (and {len(self.files) - 1} more file(s), last {writer.path.name})" if len(self.files) > 1 else ""
        self._log("info", f"recording finished: {self.path}{more}")

    def mark_failed(self, reason: str) -> None:
        """Say that the run failed without touching its file (another thread may still be writing it)."""
        self._failure = self._failure or reason
        self.note = f"failed: {self._failure}"
        self._log("error", self._failure)

    def fail(self, reason: str) -> None:
        """Stop for good after a failure: say so once, close the file, keep the caller running."""
        writer, self.writer = self.writer, None
        self._failure = self._failure or reason
        self.note = f"failed: {self._failure}"
        if writer is not None:
            writer.close()
            self._log("error", f"{self._failure}; recording stopped, {writer.path} is incomplete (readable up to its tear)")

    # -- splitting and the cap -----------------------------------------------------------------------------
    def _check(self, need: int = 0) -> None:
        """Split the file when it is due, keep the folder under the cap with room for ``need`` more bytes,
        and set the next byte budget (``need`` taken from it)."""
        writer = self.writer
        if writer is None:
            return
        reason = self._due(writer)
        if reason:
            self._split(writer, reason)
            if self.writer is None:
                return
        self._make_room(need)

    def _due(self, writer: RecordingFile) -> str:
        """Why the current file is full ('' if it is not)."""
        # Full once its bound reaches the size and it holds messages worth a chunk (or half the size): a file's
        # own records (the schemas twice, ~40 kB for ik_node's topics) never make it split on every message.
        enough = writer.message_bytes >= min(writer.chunk_size, self.max_file_size // 2)
        if self.max_file_size and writer.size() >= self.max_file_size and enough:
            return f"{writer.size() / 1e6:.1f} MB"
        age = time.monotonic() - writer.opened_at
        if self.max_duration and age >= self.max_duration:
            return f"{age:.0f} s"
        return ""

    def _split(self, writer: RecordingFile, reason: str) -> None:
        writer.close()
        if writer.error is not None:
            self.writer = writer
            self.fail(writer.error)
            return
        self._closed_inodes[writer.path] = _inode(writer.path)
        index = len(self.files)
        try:
            while True:  # skip an index someone else took (never overwrite)
                try:
                    following = self._new_file(self.folder / split_file_name(self.run, index))
                    break
                except FileExistsError:
                    index += 1
        except OSError as error:
            self.writer = None
            self.fail(f"cannot open the next file of {self.run}: {error!r}")
            return
        self._begin(following, index)
        self.writer = following
        self.files.append(following.path)
        self.note = str(following.path)
        self._log("info", f"recording continues in {following.path} ({writer.path.name} reached {reason})")
        if following.error is not None:
            self.fail(following.error)

    def _kept(self, path: Path) -> str:
        """Why the cap may not remove ``path``, a finished file of this run ('' if it may): changed since this
        run closed it (another inode), or locked — in use, or on a filesystem without flock, unprovable."""
        if _inode(path) != self._closed_inodes[path]:
            return "replaced since this run closed it"
        if is_locked(path):
            return self._no_flock() if not self._locks_work else "locked by a process that has it open"
        return ""

    def _no_flock(self) -> str:
        return (
            f"the filesystem of {self.folder} does not support flock, so no lock can show that a file of this run "
            "is no longer written (record to a local folder, or set recording.max_total_size: 0)"
        )

    def _make_room(self, need: int = 0) -> None:
        """Keep the folder's ``.mcap`` bytes (the current file by its bound, a chunk and a message to spare)
        ≤ the cap: remove this run's oldest finished files, else stop; then set the budget to what is left."""
        writer = self.writer
        if writer is None:
            return
        if not self.max_total_size:
            self._budget = max(self.max_file_size - writer.size(), 0) if self.max_file_size else 1 << 62
            return
        try:
            used = cap_used(self.folder, exclude=writer.path)
        except OSError as error:
            self.fail(f"cannot read {self.folder}: {error!r}")
            return
        total = used + writer.size() + need
        kept: dict[str, int] = {}  # why finished files of this run stay: count
        for path in [p for p in self.files if p in self._closed_inodes]:  # oldest first
            if total <= self.max_total_size:
                break
            if why := self._kept(path):
                kept[why] = kept.get(why, 0) + 1
                continue
            size = path.stat().st_size
            try:
                path.unlink()
            except OSError as error:
                self._log("warning", f"recording: could not remove {path}: {error}")
                continue
            total -= size
            self.removed.append(path)
            del self._closed_inodes[path]
            self._log(
                "info",
                f"recording: removed {path} ({size / 1e6:.1f} MB) to keep {self.folder} under "
                f"recording.max_total_size ({self.max_total_size / 1e6:.0f} MB)",
            )
        if total > self.max_total_size:
            left = "; ".join(f"{count} finished file(s) of this run kept: {why}" for why, count in kept.items())
            self.fail(
                f"{self.folder} would exceed recording.max_total_size ({self.max_total_size / 1e6:.1f} MB): "
                f"{total / 1e6:.1f} MB with this run's file, and "
                + (left if left else "no finished file of this run is left to remove")
                + " (other runs' files are never removed)"
            )
            return
        # A quarter of the room: other processes writing to the folder spend theirs meanwhile, and four writers
        # each spending a quarter of what they saw left cannot together go over.
        room = (self.max_total_size - total) // 4
        if self.max_file_size:
            room = min(room, max(self.max_file_size - writer.size(), 0))
        self._budget = max(room, 0)


def _inode(path: Path) -> tuple[int, int]:
    try:
        stat = path.stat()
    except OSError:
        return (-1, -1)
    return (stat.st_dev, stat.st_ino)


def cap_used(folder: Path, exclude: Path | None = None) -> int:
    """The bytes of ``recording.max_total_size`` that ``folder`` takes before a run's file: its ``.mcap`` files
    (``exclude``, the run's own file, left out) and :data:`CAP_RESERVE`. What the cap adds a run's file to, and
    what a node that must record checks against the cap before it starts.

    Raises:
        OSError: the folder cannot be read.
    """
    return _folder_bytes(folder, exclude) + CAP_RESERVE


def _folder_bytes(folder: Path, exclude: Path | None = None) -> int:
    """The bytes of the ``.mcap`` files in ``folder`` (not following symlinks), ``exclude`` left out."""
    total = 0
    skipped = str(exclude) if exclude is not None else None
    with os.scandir(folder) as entries:
        for entry in entries:
            if entry.name.endswith(EXTENSION) and entry.path != skipped:
                try:
                    if entry.is_file(follow_symlinks=False):
                        total += entry.stat(follow_symlinks=False).st_size
                except OSError:  # removed meanwhile
                    continue
    return total
