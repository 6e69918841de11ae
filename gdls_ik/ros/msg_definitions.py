"""Full ``ros2msg`` message definitions, concatenated the way rosbag2 writes them into MCAP schemas.

The type's own ``.msg`` text comes first; every type it uses follows once, depth-first, dependencies of a
type in sorted order, each preceded by a newline, a line of 80 ``=`` and ``MSG: pkg/Type``. Field types are
the first word of each line (``Vector3`` in package ``geometry_msgs`` means ``geometry_msgs/Vector3``). This
matches rosbag2's LocalMessageDefinitionSource, so Foxglove and ``ros2 bag`` read the schemas.
"""

from __future__ import annotations

import os
import re
import sys
from functools import cache
from pathlib import Path

DELIMITER = "=" * 80 + "\n"
PRIMITIVE_TYPES = frozenset(
    (
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
    )
)
# First word of a line, optionally followed by an array suffix, then whitespace: the field's type.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")


def type_name(message_class: type) -> str:
    """``pkg/msg/Type`` of a generated rclpy message class (``geometry_msgs.msg._twist.Twist``)."""
    package, namespace = message_class.__module__.split(".")[:2]
    return f"{package}/{namespace}/{message_class.__name__}"


@cache
def _share_dir(package: str) -> Path:
    """The package's share folder: from the ament index, else next to this Python (a venv's ``share/``)."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(package))
    except Exception:  # noqa: BLE001 - AMENT_PREFIX_PATH unset or not covering this prefix
        pass
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        candidate = Path(prefix) / "share" / package
        if candidate.is_dir():
            return candidate
    raise LookupError(f"no share folder for message package {package!r} (set AMENT_PREFIX_PATH)")


@cache
def _msg_text(package: str, namespace: str, name: str) -> str:
    path = _share_dir(package) / namespace / f"{name}.msg"
    try:
        return path.read_text()
    except OSError as error:
        raise LookupError(f"no .msg definition for {package}/{namespace}/{name}: {error}") from None


def _dependencies(text: str, package: str) -> list[str]:
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


def _split(name: str) -> tuple[str, str, str]:
    parts = name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise LookupError(f"not a message type name: {name!r}")


@cache
def message_definition(name: str) -> str:
    """The full definition of ``pkg/msg/Type`` (or ``pkg/Type``), rosbag2-style."""
    seen: set[str] = set()

    def expand(type_: str, depth: int) -> str:
        if depth <= 0:
            raise LookupError(f"message definition of {name} nests too deep")
        package, namespace, short = _split(type_)
        text = _msg_text(package, namespace, short)
        result = text
        for dependency in _dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                result += "\n" + DELIMITER + f"MSG: {dependency}\n" + expand(dependency, depth - 1)
        return result

    return expand(name, 50)


@cache
def starts_with_header(name: str) -> bool:
    """Whether the type's first field is a ``std_msgs/Header`` (its CDR then starts with the stamp)."""
    package, namespace, short = _split(name)
    for line in _msg_text(package, namespace, short).splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            return line.split()[0] in ("std_msgs/Header", "Header")
    return False
