"""The nodes as processes: ``--ros-args`` from parameter values, and stopping so that ik_node finishes its MCAP.

Used by the demo and by the tests that start nodes, so both pass parameters and stop nodes the same way.
"""

from __future__ import annotations

import contextlib
import math
import signal
import subprocess
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

#: Asks a node for its threads' stacks (``faulthandler``) before it is killed.
DUMP_SIGNAL = signal.SIGUSR1


def ros_value(value: Any) -> str:
    """A ``-p name:=value`` value in the YAML syntax ROS parses back to the same type (floats stay doubles)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isfinite(value):
            return repr(value)
        return ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    if isinstance(value, str):
        # ROS reads the value as YAML: quote what would come back as another type or not at all ('', 'true', '1.0')
        with contextlib.suppress(yaml.YAMLError):
            if value and yaml.safe_load(value) == value:
                return value
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, Sequence):
        return "[" + ", ".join(ros_value(float(v)) for v in value) + "]"  # the nodes' arrays are double arrays
    return str(value)


def ros_args(params_files: Iterable[Path] = (), parameters: Mapping[str, Any] | None = None, namespace: str = "") -> list[str]:
    """``--ros-args [-r __ns:=...] --params-file F ... -p name:=value ...``; the ``-p`` come last, so they win."""
    args = ["--ros-args"]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    for path in params_files:
        args += ["--params-file", str(path)]
    for name, value in (parameters or {}).items():
        args += ["-p", f"{name}:={ros_value(value)}"]
    return args


def stop_processes(
    processes: Mapping[str, subprocess.Popen[Any]], sig: int = signal.SIGINT, grace: float = 10.0
) -> dict[str, int]:
    """Send ``sig`` to every process still running (SIGINT: ik_node finishes its MCAP), SIGKILL what is left
    after ``grace`` s; returns each exit code. All are signalled first, so they shut down in parallel.

    Before the SIGKILL a hung node gets ``DUMP_SIGNAL``: the nodes answer it with every thread's Python stack
    on stderr (``runtime.main_for``), so the log says where it hung.
    """
    for process in processes.values():
        if process.poll() is None:
            process.send_signal(sig)
    deadline = time.monotonic() + grace
    codes: dict[str, int] = {}
    for name, process in processes.items():
        try:
            codes[name] = process.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                process.send_signal(DUMP_SIGNAL)
            try:
                codes[name] = process.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                process.kill()
                codes[name] = process.wait()
    return codes
