"""What recording costs ik_node a message: the writer it uses against the one it did not take, in one run.

    .venv/bin/python bench/recording_write.py [--cycles 20000] [--repeat 5] [--paced-cycles 5000] [--loop-seconds 4]

A node cycle at 1 kHz records about four serialized messages (a twist, a command, a status, a joint state every
tenth cycle); a flush every 500 cycles (0.5 s). Measured per message, chunk closes and compression included:

- ``anchor``: one ``bytearray +=`` of the bytes and an ``int`` bump — the floor of any writer in Python;
- ``RecordingFile.write_all``: the file alone (:class:`gdls_ik.recording.file_writer.RecordingFile`: mcap-rust
  through the Foxglove SDK; profile ros2, zstd, 64 KiB chunks, every CRC);
- ``mcap Writer.add_message``: the ``mcap`` Python package's writer, the same messages and options (the A/B);
- ``RunWriter.record_all``: what ik_node's cycle runs (the file, the run's split and cap bookkeeping).

Then the process's CPU a message when the same messages come at 1 kHz, a cycle's at a time, as in ik_node (Python
that wakes once a millisecond runs colder than in a tight loop): ``inline`` (``RunWriter.record_all`` on the
loop's thread, as ik_node records), ``thread`` (the design it replaced: the cycle appends to a queue, a writer
thread wakes every 20 ms and records what is queued), ``mcap-python`` (the ``mcap`` Writer inline). Then, for a
1 kHz loop recording four messages a cycle inline, through the thread, or not at all: how late each cycle woke
and how long its recording took (the chunk closes show in the inline p99).
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gdls_ik.recording.run import RunWriter

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

Cycle = list[tuple[str, bytes, int | None]]
Pending = collections.deque[tuple[str, bytes, int | None]]

KEYS = {
    "twist_cmd": "geometry_msgs/msg/Twist",
    "command": "std_msgs/msg/Float64MultiArray",
    "status": "std_msgs/msg/Float64MultiArray",
    "joint_states": "sensor_msgs/msg/JointState",
}


def messages(cycles: int) -> list[Cycle]:
    """The cycles' messages (key, bytes, log time), a list a cycle."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from gdls_ik.ros.conversions import twist_message

    out: list[Cycle] = []
    t = 1_700_000_000_000_000_000
    for k in range(cycles):
        t += 1_000_000
        cycle: Cycle = [("twist_cmd", bytes(serialize_message(twist_message([1e-4 * k, 0, 0, 0, 0, 0.01]))), t)]
        if k % 10 == 0:
            state = JointState(name=[f"joint_{i}" for i in range(6)], position=[0.1 * k] * 6)
            cycle.append(("joint_states", bytes(serialize_message(state)), t + 5))
        cycle.append(("command", bytes(serialize_message(Float64MultiArray(data=[1e-3 * k] * 6))), t + 10))
        cycle.append(("status", bytes(serialize_message(Float64MultiArray(data=[float(k % 7)] * 19))), t + 10))
        out.append(cycle)
    return out


def _run(folder: Path, name: str) -> RunWriter:
    from gdls_ik.recording.run import RunWriter, TopicSpec
    from gdls_ik.ros.msg_definitions import message_definition

    specs = {key: TopicSpec(f"/{key}", kind, message_definition(kind)) for key, kind in KEYS.items()}
    return RunWriter.start(folder, f"{name}-{time.perf_counter_ns()}.mcap", specs, {})


def _finish(run: RunWriter) -> None:
    run.close()
    assert run.health.ok, run.health
    for path in run.files:
        path.unlink()


class _McapPython:
    """The ``mcap`` package's Writer with the recording's options, to a file: the writer not taken."""

    def __init__(self, folder: Path) -> None:
        from mcap.writer import CompressionType, Writer

        from gdls_ik.ros.msg_definitions import message_definition

        self.path = folder / f"mcap-{time.perf_counter_ns()}.mcap"
        self.stream = self.path.open("xb")
        self.writer = Writer(
            self.stream, chunk_size=64 * 1024, compression=CompressionType.ZSTD, enable_crcs=True, enable_data_crcs=True
        )
        self.writer.start("ros2", "bench")
        self.channels = {}
        for key, kind in KEYS.items():
            schema = self.writer.register_schema(kind, "ros2msg", message_definition(kind).encode())
            self.channels[key] = self.writer.register_channel(f"/{key}", "cdr", schema)
        self.counts = dict.fromkeys(self.channels.values(), 0)

    def record_all(self, pending: Pending) -> None:
        for key, data, log_time in pending:
            channel = self.channels[key]
            self.counts[channel] += 1
            self.writer.add_message(channel, log_time, data, log_time, self.counts[channel])
        pending.clear()

    def flush(self) -> None:
        self.writer.flush()  # type: ignore[no-untyped-call]

    def close(self) -> None:
        self.writer.finish()  # type: ignore[no-untyped-call]
        self.stream.close()
        self.path.unlink()


class _ThreadWriter:
    """The design the inline recording replaced: the cycle appends its messages to a queue; a thread wakes
    every 20 ms, records what is queued (handing the GIL back every 32 messages) and flushes every 0.5 s."""

    def __init__(self, run: RunWriter) -> None:
        self.run = run
        self.queue: collections.deque[Cycle] = collections.deque()
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def record_all(self, pending: Pending) -> None:
        batch = list(pending)
        pending.clear()
        with self.lock:
            self.queue.append(batch)

    def _loop(self) -> None:
        flushed = time.monotonic()
        while not self.stop.wait(0.02):
            self._write()
            if time.monotonic() - flushed >= 0.5:
                self.run.flush()
                flushed = time.monotonic()
        self._write()

    def _write(self) -> None:
        with self.lock:
            batches, self.queue = self.queue, collections.deque()
        written = 0
        for batch in batches:
            self.run.record_all(batch)
            written += len(batch)
            if written >= 32:
                written = 0
                time.sleep(0)

    def close(self) -> None:
        self.stop.set()
        self.thread.join()


def tight(kind: str, cycles: list[Cycle], folder: Path) -> float:
    """Seconds for every message of ``cycles`` through ``kind``, back to back."""
    pending: Pending = collections.deque()
    if kind == "anchor":
        buffer, count = bytearray(), 0
        start = time.perf_counter()
        for cycle in cycles:
            for _, data, _ in cycle:
                buffer += data
                count += 1
        return time.perf_counter() - start
    if kind == "file":
        from gdls_ik.recording.file_writer import RecordingFile
        from gdls_ik.ros.msg_definitions import message_definition

        path = folder / f"file-{time.perf_counter_ns()}.mcap"
        file = RecordingFile(path)
        channels = {key: file.add_channel(f"/{key}", name, message_definition(name)) for key, name in KEYS.items()}
        write: Callable[[], None] = lambda: file.write_all(pending, channels)  # noqa: E731
        flush, close = file.flush, file.close
    elif kind == "mcap":
        writer = _McapPython(folder)
        write = lambda: writer.record_all(pending)  # noqa: E731
        flush, close = writer.flush, writer.close
    else:
        run = _run(folder, "run")
        write = lambda: run.record_all(pending)  # noqa: E731
        flush, close = run.flush, lambda: _finish(run)
    start = time.perf_counter()
    for k, cycle in enumerate(cycles):
        pending.extend(cycle)
        write()
        if k % 500 == 499:
            flush()
    close()
    elapsed = time.perf_counter() - start
    if kind == "file":
        assert file.error is None, file.error
        path.unlink()
    return elapsed


def paced_cpu(mode: str, cycles: list[Cycle], folder: Path) -> float:
    """The process's CPU time (s, every thread) for ``cycles`` handed over at 1 kHz, flushes included."""
    pending: Pending = collections.deque()
    run = _run(folder, mode) if mode in ("inline", "thread") else None
    mcap = _McapPython(folder) if mode == "mcap-python" else None
    thread = _ThreadWriter(run) if mode == "thread" and run is not None else None
    cpu = time.process_time()
    due = flushed = time.perf_counter()
    for cycle in cycles:
        due += 0.001
        while (now := time.perf_counter()) < due:
            time.sleep(max(due - now - 0.0002, 0.0))
        pending.extend(cycle)
        if thread is not None:
            thread.record_all(pending)
        elif run is not None:
            run.record_all(pending)
        elif mcap is not None:
            mcap.record_all(pending)
        pending.clear()
        if now - flushed > 0.5 and thread is None:
            if run is not None:
                run.flush()
            elif mcap is not None:
                mcap.flush()
            flushed = now
    if thread is not None:
        thread.close()
    if run is not None:
        run.close()
    if mcap is not None:
        mcap.close()
    cpu = time.process_time() - cpu
    if run is not None:
        assert run.health.ok, run.health
        for path in run.files:
            path.unlink()
    return cpu


def loop_cost(mode: str, folder: Path, seconds: float) -> str:
    """A 1 kHz loop recording four 204-byte messages a cycle: how late each cycle woke and how long its own
    recording took, p50 / p99 / max in µs."""
    run = _run(folder, f"loop-{mode}")
    thread = _ThreadWriter(run) if mode == "thread" else None
    late: list[float] = []
    spent: list[float] = []
    data = b"\x00\x01\x00\x00" + bytes(200)
    pending: Pending = collections.deque()
    begin = time.perf_counter()
    due, flushed = begin + 0.001, begin
    while due - begin < seconds:
        while (now := time.perf_counter()) < due:
            time.sleep(max(due - now - 0.0002, 0.0))
        late.append(now - due)
        start = time.perf_counter()
        stamp = time.time_ns()
        pending.extend(("status", data, stamp) for _ in range(4))
        if thread is not None:
            thread.record_all(pending)
        elif mode == "inline":
            run.record_all(pending)
            if start - flushed > 0.5:
                run.flush()
                flushed = start
        pending.clear()
        spent.append(time.perf_counter() - start)
        due += 0.001
    if thread is not None:
        thread.close()
    _finish(run)

    def row(values: list[float]) -> str:
        values.sort()
        return " / ".join(f"{values[int(q * (len(values) - 1))] * 1e6:.0f}" for q in (0.5, 0.99, 1.0))

    return f"{mode:7s} woke late {row(late):>20s}   recording took {row(spent):>18s}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=20_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--loop-seconds", type=float, default=4.0, help="each 1 kHz loop's length (0: none)")
    parser.add_argument("--paced-cycles", type=int, default=5000, help="cycles of each paced CPU run (0: none)")
    args = parser.parse_args()
    cycles = messages(args.cycles)
    count = sum(len(c) for c in cycles)
    names = {
        "anchor": "anchor (bytearray +=)",
        "file": "RecordingFile.write_all (mcap-rust)",
        "mcap": "mcap Writer.add_message (Python)",
        "run": "RunWriter.record_all (ik_node's)",
    }
    with tempfile.TemporaryDirectory() as folder:
        runs: dict[str, list[float]] = collections.defaultdict(list)
        for _ in range(args.repeat):  # interleaved: a busy machine slows every row alike
            for kind in names:
                runs[kind].append(tight(kind, cycles, Path(folder)))
    anchor = min(runs["anchor"]) / count
    load = os.getloadavg()[0]
    print(f"{count} messages ({args.cycles} cycles), best of {args.repeat}; load {load:.1f}")
    print(f"{'writer':38s} {'µs/message':>10s} {'× anchor':>9s}")
    for kind, times in runs.items():
        per = min(times) / count
        print(f"{names[kind]:38s} {per * 1e6:10.3f} {per / anchor:9.1f}")
    if args.paced_cycles > 0:
        paced = cycles[: args.paced_cycles]
        handed = sum(len(c) for c in paced)
        print(f"\nCPU µs a message above the loop's own, handed over at 1 kHz ({args.paced_cycles} cycles, two rounds):")
        with tempfile.TemporaryDirectory() as folder:
            for round_ in (1, 2):
                cpu = {mode: paced_cpu(mode, paced, Path(folder)) for mode in ("none", "inline", "thread", "mcap-python")}
                rows = [f"{m} {(c - cpu['none']) / handed * 1e6:.1f}" for m, c in cpu.items() if m != "none"]
                print(f"  round {round_}: " + ", ".join(rows))
    if args.loop_seconds > 0:
        print("\na 1 kHz loop, four messages a cycle (µs, p50 / p99 / max):")
        with tempfile.TemporaryDirectory() as folder:
            for mode in ("none", "inline", "thread") * 2:
                print(loop_cost(mode, Path(folder), args.loop_seconds))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
