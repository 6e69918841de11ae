"""Write tuned parameters into a ROS 2 params file (``--ros-args --params-file``), merging, atomically.

The keys go under ``<node>: ros__parameters:`` (node ``ik_node`` by default). An existing file keeps every other
key, node section and comment: the merge is ruamel.yaml's comment-preserving round trip, and the result is
checked by parsing it with PyYAML (what the package's readers use; rcl reads the same YAML 1.1 scalars). The
write goes to a temporary file in the
same folder, is fsynced and renamed over the target (``os.replace``): a reader, or a tuner killed at any
moment, sees the old file or the new one, never a torn one.

Provenance is a comment block at the top of the file (between :data:`BEGIN` and :data:`END`, YAML after
``# ``), replaced by every tune. Comments because ``rcl_yaml_param_parser`` takes every top-level key as a node
name and rejects a mapping without ``ros__parameters`` ("Cannot have a value before ros__parameters"); a
sibling ``gdls_tune: ros__parameters:`` section would parse but would hand a node named gdls_tune parameters.
"""

from __future__ import annotations

import copy
import io
import math
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import yaml
from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap
from ruamel.yaml.scalarstring import SingleQuotedScalarString

from gdls_ik.exceptions import GdlsIkError

BEGIN = "# >>> gdls-tune provenance (rewritten by every tune; comments, ignored by ROS) >>>"
END = "# <<< gdls-tune provenance <<<"
PARAMETERS = "ros__parameters"
_PLAIN = re.compile(r"^[A-Za-z_][A-Za-z0-9_./-]*$")
_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n", "~"}


class ParamsFileError(GdlsIkError):
    """A params file cannot be read, is not a ROS 2 params file, or cannot be written."""


def format_value(value: Any) -> str:
    """A parameter value as a YAML scalar that PyYAML and rcl_yaml_param_parser read back with the same type.

    Floats keep a ``.`` (``1.0e-05``, ``0.0``) so neither parser reads them as integers or strings, and use
    the shortest repr that round-trips exactly.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ParamsFileError(f"cannot write a non-finite parameter value {value!r}")
        text = repr(value)
        if "e" in text and "." not in text:
            text = text.replace("e", ".0e")
        elif "." not in text and "e" not in text:
            text += ".0"
        return text
    if isinstance(value, str):
        if _PLAIN.match(value) and value.lower() not in _YAML_WORDS:
            return value
        return yaml.safe_dump(value, default_style="'").strip().removesuffix("...").strip()
    raise ParamsFileError(f"unsupported parameter value {value!r}")


def validate_params(data: Any, source: str) -> dict[str, Any]:
    """``data`` (parsed YAML) as a params mapping, or ParamsFileError saying why it is not one.

    The shape ``rcl_yaml_param_parser`` takes: top-level keys are node names (or namespaces, nesting), and
    each node's mapping holds ``ros__parameters`` with a mapping of parameters.
    """
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ParamsFileError(f"{source} is not a ROS 2 params file: expected a mapping of node names, got {type(data).__name__}")

    def check(mapping: dict[Any, Any], where: str) -> None:
        for key, value in mapping.items():
            path = f"{where}{key}"
            if not isinstance(key, str):
                raise ParamsFileError(f"{source} is not a ROS 2 params file: key {key!r} is not a node name")
            if key == PARAMETERS:
                if value is not None and not isinstance(value, dict):
                    raise ParamsFileError(f"{source} is not a ROS 2 params file: {path} is not a mapping")
                continue
            if not isinstance(value, dict):
                raise ParamsFileError(f"{source} is not a ROS 2 params file: {path} has a value before {PARAMETERS}")
            check(value, path + ".")

    check(data, "")
    return data


def load_params_file(path: Path) -> tuple[str, dict[str, Any]]:
    """The text and validated mapping of an existing params file ('' and {} when it does not exist)."""
    if not path.exists():
        return "", {}
    if not path.is_file():
        raise ParamsFileError(f"{path} is not a regular file")
    try:
        text = path.read_text()
        data = yaml.safe_load(text)
    except (OSError, UnicodeDecodeError) as error:
        raise ParamsFileError(f"cannot read {path}: {error}") from None
    except yaml.YAMLError as error:
        raise ParamsFileError(f"{path} is not valid YAML: {str(error).splitlines()[0]}") from None
    return text, validate_params(data, str(path))


def check_writable(path: Path) -> None:
    """Raise ParamsFileError unless ``path`` can be merged into and replaced (checked before a long tune)."""
    target = Path(os.path.realpath(path))
    folder = target.parent
    if not folder.is_dir():
        raise ParamsFileError(f"cannot write {path}: folder {folder} does not exist")
    try:  # what atomic_write will do: a temporary file beside the target (os.access answers yes to root)
        descriptor, probe = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".probe")
    except OSError as error:
        raise ParamsFileError(f"cannot write {path}: folder {folder} takes no new file ({error.strerror or error})") from None
    os.close(descriptor)
    os.unlink(probe)
    text, data = load_params_file(target)
    render(text, data, "ik_node", {}, None)  # the file's own values written back: what the merge will do


def node_key(data: dict[str, Any], node: str) -> str:
    """The spelling of ``node``'s section in ``data`` (``ik_node`` or ``/ik_node``), ``node`` if absent."""
    for key in (node, "/" + node.lstrip("/"), node.lstrip("/")):
        if key in data:
            return key
    return node


def merged(data: dict[str, Any], node: str, parameters: dict[str, Any]) -> dict[str, Any]:
    """``data`` with ``parameters`` set under ``node``'s ``ros__parameters`` (a new mapping)."""
    out = copy.deepcopy(data)
    section = out.setdefault(node_key(out, node), {})
    if not isinstance(section.get(PARAMETERS), dict):
        section[PARAMETERS] = {}
    section[PARAMETERS].update(parameters)
    return out


def _round_trip() -> YAML:
    """ruamel.yaml's round-trip loader/dumper, writing new values as :func:`format_value` spells them."""
    rt = YAML(typ="rt")
    rt.preserve_quotes = True
    rt.width = 4096  # never fold a long value onto a second line
    rt.indent(mapping=2, sequence=4, offset=2)
    rt.representer.add_representer(float, _represent_float)
    return rt


def _represent_float(representer: Any, value: float) -> Any:
    """A float of the file: its shortest round-trip spelling, or YAML's ``.inf`` / ``-.inf`` / ``.nan`` for one
    the file already holds (``max_joint_acceleration: .inf`` means none; a new value is never non-finite:
    :func:`_new_value` refuses it)."""
    if not math.isfinite(value):
        text = ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
        return representer.represent_scalar("tag:yaml.org,2002:float", text)
    return representer.represent_scalar("tag:yaml.org,2002:float", format_value(value))


def _new_value(value: Any) -> Any:
    """``value`` as ruamel.yaml should write it: a string quoted where :func:`format_value` quotes it.

    ruamel.yaml follows YAML 1.2 and would write ``yes`` or ``on`` plain, which PyYAML and rcl (YAML 1.1) read
    as booleans. (Plain floats go through :func:`_represent_float`; the values already in the file load as
    ruamel's own scalar types and keep their spelling.)
    """
    if isinstance(value, str) and format_value(value) != value:
        return SingleQuotedScalarString(value)
    format_value(value)  # refuses non-finite and unsupported values
    return value


def _edited(text: str, node: str, parameters: dict[str, Any]) -> str:
    """``text`` with ``parameters`` set under ``node``'s ``ros__parameters``, every other line and comment kept.

    ruamel.yaml's round trip keeps comments, key order, quoting and flow style; a value set on an existing key
    keeps that key's end-of-line comment; new keys go at the end of the node's parameters, a new node section
    at the end of the file.
    """
    rt = _round_trip()
    document = rt.load(text) if text.strip() else None
    if document is None:  # empty, or comments only: append the section below whatever is there
        values = CommentedMap((name, _new_value(value)) for name, value in parameters.items())
        section = CommentedMap({node: CommentedMap({PARAMETERS: values})})
        stream = io.StringIO()
        rt.dump(section, stream)
        before = text if not text or text.endswith("\n") else text + "\n"
        return before + stream.getvalue()
    key = node_key(document, node)
    if key not in document or document[key] is None:
        document[key] = CommentedMap()
    if not isinstance(document[key].get(PARAMETERS), dict):
        document[key][PARAMETERS] = CommentedMap()
    target = document[key][PARAMETERS]
    for name, value in parameters.items():
        target[name] = _new_value(value)
    stream = io.StringIO()
    rt.dump(document, stream)
    return stream.getvalue()


def strip_provenance(text: str) -> str:
    """``text`` without a provenance block (and the blank line after it)."""
    pattern = re.compile(rf"^{re.escape(BEGIN)}\n(?:.*\n)*?{re.escape(END)}\n\n?", re.MULTILINE)
    return pattern.sub("", text)


def provenance_block(provenance: dict[str, Any]) -> str:
    """The comment block: :data:`BEGIN`, the provenance as YAML behind ``# ``, :data:`END`."""
    body = yaml.safe_dump(provenance, sort_keys=False, allow_unicode=True, default_flow_style=None, width=120)
    return "\n".join([BEGIN, *(f"# {line}".rstrip() for line in body.splitlines()), END]) + "\n"


def read_provenance(path: Path) -> dict[str, Any] | None:
    """The provenance a tune recorded in ``path``, or None."""
    text = Path(path).read_text()
    match = re.search(rf"^{re.escape(BEGIN)}\n((?:.*\n)*?){re.escape(END)}$", text, re.MULTILINE)
    if match is None:
        return None
    data = yaml.safe_load("\n".join(line[2:] if line.startswith("# ") else line[1:] for line in match.group(1).splitlines()))
    return data if isinstance(data, dict) else None


def render(text: str, data: dict[str, Any], node: str, parameters: dict[str, Any], provenance: dict[str, Any] | None) -> str:
    """The new file text: ``text`` merged with ``parameters``, provenance block on top; checked by parsing."""
    expected = merged(data, node, parameters)
    edited = _edited(strip_provenance(text), node, parameters)
    out = (provenance_block(provenance) + "\n" if provenance else "") + edited
    if _parse(out) != expected:
        raise ParamsFileError("internal error: the merged params file does not parse back to the merged values")
    return out


def _parse(text: str) -> Any:
    try:
        return yaml.safe_load(text) or {}
    except yaml.YAMLError:
        return None


def atomic_write(path: Path, text: str) -> None:
    """Replace ``path`` by ``text`` through a fsynced temporary file in the same folder and ``os.replace``."""
    target = Path(os.path.realpath(path))  # through a symlink, replace the file it points to
    mode = target.stat().st_mode & 0o7777 if target.exists() else None
    try:
        descriptor, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as error:
        raise ParamsFileError(f"cannot write {path}: {error}") from None
    try:
        with os.fdopen(descriptor, "w") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(temporary, mode if mode is not None else 0o644)
        os.replace(temporary, target)
    except BaseException as error:
        Path(temporary).unlink(missing_ok=True)
        if isinstance(error, OSError):
            raise ParamsFileError(f"cannot write {path}: {error}") from None
        raise
    try:  # make the rename itself durable
        folder = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(folder)
        finally:
            os.close(folder)
    except OSError:
        pass


def write_parameters(
    path: Path, parameters: dict[str, Any], provenance: dict[str, Any] | None = None, node: str = "ik_node"
) -> None:
    """Merge ``parameters`` into ``path``'s ``node`` section and replace the file atomically.

    Raises:
        ParamsFileError: the existing file is unreadable or not a params file, or the folder is not writable;
            the file is then untouched.
    """
    path = Path(path)
    text, data = load_params_file(Path(os.path.realpath(path)))
    atomic_write(path, render(text, data, node, parameters, provenance))
