"""ik_node's per-cycle Python in process: the callbacks called directly, warm, with real publishers.

    .venv/bin/python bench/node_cycle.py [--cycles 5000] [--rounds 7]

Each configuration runs in its own process, interleaved round by round: a twist every cycle and a new joint
state every cycle (bench/node_latency.py's hard row) or every tenth, recording on or off. Prints the best round's
µs a cycle, of the cycle's thread (wall) and of the process's CPU (every thread).
The joint states differ from one another (a moving arm), but in the row of an arm at rest. There is one path
(the kernel for FK, J and the solve; the Python cycle; no compiled twin to compare against); the node's CPU
against a relay over DDS is bench/node_latency.py's.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import timeit

CONFIGS = [  # (joint state every k-th cycle, recording; a negative k: the same state each time, an arm at rest)
    (1, True),
    (1, False),
    (-1, True),
    (10, True),
    (10, False),
]


def worker(every: int, recording: bool, cycles: int) -> tuple[float, float]:
    """µs a cycle of one round, in this process: the cycle's wall time (the callbacks' thread) and the process's
    CPU time (every thread; the recording's file finished at the end)."""
    import rclpy
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Twist
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from gdls_ik.ros.ik_node import IkNode

    rclpy.init()
    folder = tempfile.mkdtemp(prefix="gdls_cycle_")
    overrides = {
        "robot": "irb2000",
        "recording.enabled": recording,
        "recording.folder": folder,
        "max_joint_acceleration": float("inf"),
        "command_timeout": 0.5,
        "joint_state_timeout": 0.5,
        "trigger": "twist",
        "rate_hz": 1000.0,
    }
    node = IkNode(overrides=overrides)
    node.own_the_clock()  # as the ik_node executable runs: no rcl timer to postpone
    node.create_subscription(Float64MultiArray, "joint_velocity_cmd", lambda _: None, 10)  # a reader
    names = [f"joint_{i}" for i in range(1, 7)]
    states, twists = [], []
    for i in range(10):
        state = JointState(name=names, position=[0.3 + 1e-4 * i, 0.4, -1.2, 0.5, 0.9, -0.4], velocity=[0.0] * 6)
        state.header.stamp = Time(sec=100, nanosec=i * 1000)
        states.append(bytes(serialize_message(state)))
        twist = Twist()
        twist.linear.x = 0.01 * (1 + i)
        twists.append(bytes(serialize_message(twist)))
    k = [0]

    def cycle() -> None:
        k[0] += 1
        if k[0] % every == 0:
            node._on_joint_state(states[k[0] % 10 if every > 0 else 0])
        node._on_twist(twists[k[0] % 10])
        node._schedule._tokens = 8.0  # the token bucket allows 2 kHz sustained: keep every twist a cycle

    for _ in range(2000):
        cycle()
    codes = node.diagnostics.window.codes
    assert sum(codes.values()) > 1900 and codes[max(codes, key=codes.get)] > 1900  # one code: the cycles solve
    node.recorder.flush() if node.recorder is not None else None
    cpu0 = time.process_time()
    took = timeit.timeit(cycle, number=cycles) / cycles * 1e6
    node.close()
    cpu = (time.process_time() - cpu0) / cycles * 1e6
    node.destroy_node()
    rclpy.shutdown()
    shutil.rmtree(folder, ignore_errors=True)  # the recording
    return took, cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=5000)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--worker", default="", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        every, recording = json.loads(args.worker)
        print(json.dumps(worker(every, recording, args.cycles)))
        return 0
    best: dict[tuple[int, bool], float] = {}
    best_cpu: dict[tuple[int, bool], float] = {}
    load = os.getloadavg()[0]
    for _ in range(args.rounds):
        for every, recording in CONFIGS:
            env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "77"))
            env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
            command = [sys.executable, __file__, "--cycles", str(args.cycles), "--worker", json.dumps([every, recording])]
            out = subprocess.run(command, env=env, capture_output=True, text=True, check=True).stdout
            took, cpu = json.loads(out.strip().splitlines()[-1])
            best[(every, recording)] = min(best.get((every, recording), float("inf")), took)
            best_cpu[(every, recording)] = min(best_cpu.get((every, recording), float("inf")), cpu)
    after = os.getloadavg()[0]
    print(f"ik_node's cycle in process, best of {args.rounds} rounds of {args.cycles} cycles; load {load:.1f} → {after:.1f}")
    print()
    print("| a cycle | recording | µs (the cycle's thread) | CPU µs (the process, all threads) |")
    print("|---|---|---:|---:|")
    for every, recording in CONFIGS:
        what = "a twist and a new joint state" if every == 1 else f"a twist, a new joint state every {every}th"
        what = what if every > 0 else "a twist and the same joint state again (an arm at rest)"
        key = (every, recording)
        print(f"| {what} | {'on' if recording else 'off'} | {best[key]:.1f} | {best_cpu[key]:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
