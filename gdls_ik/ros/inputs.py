"""ik_node's inputs: the raw bytes of twist_cmd, ~/target_pose, joint_states and robot_description, to the
controller.

The subscription callbacks only keep bytes and arrival times (:meth:`CommandInputs.twist_arrives`,
:meth:`CommandInputs.state_arrives`: O(1), they never raise); the control cycle decodes what it uses
(:meth:`CommandInputs.apply`) with the one CDR decoder (:mod:`gdls_ik.messages.cdr`) — the latest twist and
pose target if new (the later of the two last, so the latest command wins), and the joint states newest first
down to the first one accepted. Every refusal is counted by the
controller and said in one throttled line per kind.

A robot_description is parsed in a worker process (:class:`DescriptionLoader`): Pinocchio's URDF parser
holds the GIL (a 5000-link URDF took 430 ms of the loop's time on the executor thread), so no thread would
do. The loop keeps running on the old model (or publishing NO_ROBOT_MODEL) until the cycle picks up the new
one. A description above :data:`MAX_DESCRIPTION_BYTES` is refused before anything is decoded, one above
:data:`~gdls_ik.kinematics.urdf.MAX_URDF_LINKS` links before it is parsed. What stays on the node's side is
unpickling the parsed robot (~4 ms for a UR5e's 13 links, ~9 ms for 900, unloaded: the Robot's Pinocchio
data grows with its links) and switching the controller to it (~5 ms).

**Large messages and the allocator.** A subscription's take is rclpy's, on the executor thread, holding the GIL,
before any of our code can look at the size: it copies the message into fresh buffers (rcl's serialized
message, then the Python ``bytes``). glibc serves such buffers above its mmap threshold (128 KiB at start) by a
new mmap each time and unmaps them when freed, so every 6 MB JointState took ~4 360 page faults: a 20-50 ms
take on this VM, a gap in the cycle a publisher could cause at will. :func:`reuse_message_memory` (called by
:class:`CommandInputs`, once per process) has glibc serve buffers up to :data:`HEAP_UP_TO` from the heap and
keep up to :data:`KEEP_FREED` of freed heap for reuse, and grows the heap by :data:`HEAP_RESERVE` at once
(touched, then freed): the same take is then ~2 ms with no page faults, from the first message on (a first
6 MB message still faulted ~900 pages). The price is that reserve, resident from the start, and what larger
floods leave (up to :data:`KEEP_FREED`). A message above :data:`HEAP_UP_TO` is still mmapped; the one topic
where a legal message may be that large, robot_description, is therefore not taken in the node's process at all
(:mod:`gdls_ik.ros.description_listener`).
"""

from __future__ import annotations

import collections
import ctypes
import multiprocessing
import os
import platform
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor

from gdls_ik.control.controller import IkController
from gdls_ik.exceptions import GdlsIkError, InvalidInputError
from gdls_ik.kinematics import Robot, robot_from_urdf
from gdls_ik.kinematics.urdf import MAX_URDF_BYTES
from gdls_ik.messages.cdr import JointStateDecoder, decode_pose_stamped, decode_string, decode_twist, decode_twist_stamped
from gdls_ik.ros.runtime import Gate

#: Joint states a cycle looks back over, newest first: a sender of garbage beside the driver cannot hide it.
STATE_RING = 8
WARN_EVERY = 1.0  # s, throttle of the rejected-input warnings
#: The largest robot_description (serialized bytes) a node takes: the URDF bound and the String's header.
MAX_DESCRIPTION_BYTES = MAX_URDF_BYTES + 8


def oversize_description(size: int) -> str | None:
    """Why a robot description message of ``size`` bytes is refused before anything is decoded, or None."""
    if size > MAX_DESCRIPTION_BYTES:
        return f"{size} bytes: more than the {MAX_DESCRIPTION_BYTES} a robot description may have"
    return None


#: A parse that has not ended this long after it was handed to the worker (s) is abandoned: the worker is killed
#: and the description refused, so a parser that hangs cannot block every later description. Generous: it
#: includes the worker's start and Pinocchio's import (~1-2 s, more on a loaded machine); a URDF within the
#: bounds parses in well under a second.
PARSE_DEADLINE = 60.0
#: What a parse gives: the robot and its model YAML, or why the description was refused.
Loaded = tuple[Robot, str] | str
#: Allocations up to this size come from glibc's heap (its largest mmap threshold on 64-bit), not a new mmap.
HEAP_UP_TO = 32 * 1024 * 1024
#: Freed memory at the heap's top kept for reuse (not returned to the OS) up to this size.
KEEP_FREED = 128 * 1024 * 1024
#: Heap grown (and its pages touched) at once: a 6 MB message's take uses ~17 MB of buffers.
HEAP_RESERVE = 24 * 1024 * 1024
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)
_memory_reused: bool | None = None


def reuse_message_memory() -> bool:
    """Have glibc reuse freed message buffers instead of mapping fresh pages for each large message (module
    docstring); once per process. Whether the settings are in effect (False off glibc)."""
    global _memory_reused
    if _memory_reused is None:
        _memory_reused = False
        if platform.libc_ver()[0] == "glibc":
            try:
                libc = ctypes.CDLL(None)
                _memory_reused = bool(libc.mallopt(_M_MMAP_THRESHOLD, HEAP_UP_TO) and libc.mallopt(_M_TRIM_THRESHOLD, KEEP_FREED))
            except (OSError, AttributeError):
                pass
            if _memory_reused:
                reserve = b"\x01" * HEAP_RESERVE  # filled, so its pages are faulted in now, not in a take
                del reserve
    return _memory_reused


class CommandInputs:
    """The twist and joint-state inputs of one node: bytes kept by the callbacks, decoded by the cycle."""

    def __init__(self, stamped: bool, warn: Callable[[str], None]) -> None:
        reuse_message_memory()
        self._stamped = stamped
        self._say = warn
        self._twist_in: tuple[bytes, float] | None = None  # the latest twist's bytes and arrival time
        self._twist_used: tuple[bytes, float] | None = None
        self._pose_in: tuple[bytes, float] | None = None  # the latest pose target's bytes and arrival time
        self._pose_used: tuple[bytes, float] | None = None
        self._states: collections.deque[tuple[bytes, float]] = collections.deque(maxlen=STATE_RING)
        self._refused_state = b""
        self._decoder = JointStateDecoder()
        self._gates = {"twist": Gate(WARN_EVERY), "pose": Gate(WARN_EVERY), "state": Gate(WARN_EVERY)}
        self.received = 0  # raw twist, pose target and joint state messages, decodable or not
        #: Inputs the cycles decoded, and joint states a newer one superseded before they were decoded.
        self.taken = {"twists": 0, "joint_states": 0, "superseded_joint_states": 0}  # pose targets: the controller's

    def twist_arrives(self, data: bytes, now: float) -> None:
        self.received += 1
        self._twist_in = (data, now)

    def pose_arrives(self, data: bytes, now: float) -> None:
        self.received += 1
        self._pose_in = (data, now)

    def state_arrives(self, data: bytes, now: float) -> None:
        self.received += 1
        self._states.append((data, now))  # the ring keeps the newest STATE_RING

    def apply(self, controller: IkController) -> None:
        """The latest twist if it is new; the joint states newest first, down to the first one accepted (older
        ones are superseded, not decoded), a sender repeating a refused message costing one comparison."""
        twist, pose = self._twist_in, self._pose_in
        twist_new = twist is not None and twist is not self._twist_used
        if pose is not None and pose is not self._pose_used:
            if twist_new and twist is not None and twist[1] > pose[1]:  # both new: the later one last, so it wins
                self._take_pose(controller)
                self._take_twist(controller)
            else:
                if twist_new:
                    self._take_twist(controller)
                self._take_pose(controller)
        elif twist_new:
            self._take_twist(controller)
        states, taken = self._states, self.taken
        while states:  # newest first (most cycles: none, twists come faster than joint states)
            data, received = states.pop()
            taken["joint_states"] += 1
            if data == self._refused_state:
                controller.reject_joint_state()
                continue
            if self._apply_state(controller, data, received):
                taken["superseded_joint_states"] += len(states)
                states.clear()
                break
            self._refused_state = data

    def _take_twist(self, controller: IkController) -> None:
        self._twist_used = twist = self._twist_in
        assert twist is not None
        self.taken["twists"] += 1
        self._apply_twist(controller, *twist)

    def _take_pose(self, controller: IkController) -> None:
        self._pose_used = pose = self._pose_in
        assert pose is not None
        data, received = pose
        try:
            position, orientation, frame = decode_pose_stamped(data)
        except ValueError as error:  # MalformedMessageError: bytes that are not a PoseStamped
            controller.reject_pose_target()
            self._warn("pose", f"rejected pose target: cannot decode it: {error}")
            return
        try:
            controller.set_pose_target(position, orientation, frame, received)
        except InvalidInputError as error:  # non-finite, not a unit quaternion, a frame not of the chain
            self._warn("pose", f"rejected pose target: {error}")

    def _apply_twist(self, controller: IkController, data: bytes, received: float) -> None:
        try:
            if self._stamped:
                values, frame = decode_twist_stamped(data)
            else:
                values, frame = decode_twist(data), ""
        except ValueError as error:  # MalformedMessageError: bytes that are not a twist
            controller.reject_twist()
            self._warn("twist", f"rejected twist: cannot decode it: {error}")
            return
        try:
            controller.set_twist(values, frame, received)
        except InvalidInputError as error:  # refused by the controller (non-finite, too fast, unknown frame)
            self._warn("twist", f"rejected twist: {error}")

    def _apply_state(self, controller: IkController, data: bytes, received: float) -> bool:
        try:
            names, positions = self._decoder.decode(data)
        except ValueError as error:  # MalformedMessageError: bytes that are not a joint state
            controller.reject_joint_state()
            self._warn("state", f"rejected joint state: cannot decode it: {error}")
            return False
        try:
            controller.set_joint_state(names, positions, received)
        except InvalidInputError as error:
            self._warn("state", f"rejected joint state: {error}")
            return False
        return True

    def _warn(self, kind: str, text: str) -> None:
        gate = self._gates[kind]
        if gate.open():  # one comparison when closed: rclpy's own throttle costs ~0.2 ms a call
            self._say(text + gate.suppressed_note())


def robot_from_description(data: bytes, base_link: str | None, tip_link: str | None) -> tuple[Robot, str]:
    """The robot of a serialized std_msgs/String holding a URDF and its model YAML (:meth:`Robot.to_yaml`, what
    a recording's metadata holds: ~0.1 s of Python for a UR5e, done here too), what the worker runs.

    Raises:
        GdlsIkError: bytes that are no String, text that is no URDF (a robot name or a path is not read), or a
            URDF refused (too large, too many links, not a controllable model: :func:`gdls_ik.kinematics.urdf.urdf_chain`).
    """
    try:
        text = decode_string(data, MAX_DESCRIPTION_BYTES)
    except ValueError as error:
        raise GdlsIkError(f"not a robot description: {error}") from None
    robot = robot_from_urdf(text, base_link, tip_link, "the description")
    return robot, robot.to_yaml()


def start_worker(node_pid: int) -> None:
    """In a worker process of the node (the model parser, the description listener), first: niced (on a
    machine of two cores a long parse must not take the loop's core), and gone within a second of its node (a
    node killed with SIGKILL leaves no one to shut the pool down)."""
    os.nice(10)

    def watch() -> None:
        while os.getppid() == node_pid:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, name="node watch", daemon=True).start()


def _warm_up() -> None:
    """Nothing: the worker imports this module to run it, and with it Pinocchio (~1-2 s), before the first
    description arrives."""


class DescriptionLoader:
    """Parses robot descriptions in one worker process, the newest first: at most one parse runs, and a
    description arriving meanwhile replaces any other still waiting (only the newest matters).

    :meth:`offer` (the subscription callback) never blocks; :meth:`take` (the control cycle) returns the
    outcome once — the robot and its model YAML, or the reason it was refused (a str) — else None, one
    attribute read while nothing is ready. The worker starts with the loader (spawned: forking a process that
    runs DDS threads is not safe) and imports its modules at once.
    """

    def __init__(self, base_link: str | None, tip_link: str | None, deadline: float = PARSE_DEADLINE) -> None:
        self._links = (base_link, tip_link)
        self.deadline = deadline
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()
        self._running = False
        self._waiting: bytes | None = None
        self._ready: Loaded | None = None
        self._current: Future[tuple[Robot, str]] | None = None  # the parse under way (its outcome is taken)
        self._started = 0.0  # when it was handed to the worker (monotonic s)
        self.offered = 0
        self._start_pool().submit(_warm_up)

    def _start_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            context = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=start_worker, initargs=(os.getpid(),))
        return self._pool

    def offer(self, data: bytes) -> str | None:
        """Queue ``data`` for parsing; the reason it is refused outright (too large), else None."""
        self.offered += 1
        refused = oversize_description(len(data))
        if refused is not None:
            return refused
        with self._lock:
            if self._running:
                self._waiting = data
                return None
            self._running = True
        self._submit(data)
        return None

    def _submit(self, data: bytes) -> None:
        try:
            future = self._start_pool().submit(robot_from_description, data, *self._links)
        except RuntimeError as error:  # the pool is shut down, or its worker died
            self._finished(f"the model worker is gone: {error}")
            return
        self._started = time.monotonic()
        self._current = future
        future.add_done_callback(self._done)

    def _abandon(self) -> None:
        """The parse under way is past :attr:`deadline`: kill the worker (the next description starts a new one)
        and refuse the description; its future's outcome, if it ever comes, is ignored."""
        with self._lock:
            if not self._running or self._current is None:
                return
            self._current = None
            pool, self._pool = self._pool, None
        if pool is not None:
            # concurrent.futures has no way to stop a running call: end its process (its only worker).
            for process in list(getattr(pool, "_processes", {}).values()):
                process.kill()
            pool.shutdown(wait=False, cancel_futures=True)
        self._finished(f"parsing took longer than {self.deadline:g} s: the description is refused (the worker was restarted)")

    def _done(self, future: Future[tuple[Robot, str]]) -> None:
        if future is not self._current:  # abandoned: its outcome was already given
            return
        try:
            outcome: Loaded = future.result()
        except GdlsIkError as error:
            outcome = str(error)
        except Exception as error:  # noqa: BLE001 - the worker died (BrokenProcessPool) or was cancelled
            outcome = f"the model worker failed: {error!r}"
            self._pool = None  # a broken pool takes no more work: the next description starts a new one
        self._finished(outcome)

    def _finished(self, outcome: Loaded) -> None:
        with self._lock:
            self._ready = outcome
            data, self._waiting = self._waiting, None
            self._running = data is not None
        if data is not None:
            self._submit(data)

    def take(self) -> Loaded | None:
        if self._ready is None:
            if self._running and time.monotonic() - self._started > self.deadline:
                self._abandon()
            return None
        with self._lock:
            ready, self._ready = self._ready, None
        return ready

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
