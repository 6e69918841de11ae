"""Which files make a run: the ``gdls_ik`` metadata record of a file read without the rest, the split files of
a run found from any one of them or their folder, and duplicates told apart (docs/recording.md).

A run may be split into several files (``<run>.mcap``, ``<run>_0001.mcap``, …); :func:`run_files` finds them
in ``split_index`` order. Two files claiming one place in a run (a copy beside the original: both say
``split_index`` 0) are one file read twice: :func:`distinct_files` keeps one and says so.
"""

from __future__ import annotations

import errno
import glob
import hashlib
import os
from pathlib import Path

from gdls_ik.recording.format import EXTENSION, split_file_name, split_run_name
from gdls_ik.recording.opening import RecordingError, open_regular, read_metadata


def _run_of(path: Path) -> tuple[str, int]:
    """The run a file belongs to and its index in it: from the metadata, else from the name."""
    metadata = read_metadata(path)
    if metadata.get("run"):
        try:
            return metadata["run"], int(metadata.get("split_index", "0"))
        except ValueError:
            return metadata["run"], 0
    split = split_run_name(path.name)
    return split if split is not None else (path.stem, 0)


def run_files(path: str | Path) -> list[Path]:
    """The files of the run ``path`` names — any one of its files, or a folder holding one run — in order.

    A file whose metadata names no run (a recording from before runs were split) is a run of its own.

    Raises:
        RecordingError: nothing there, a symlink loop, a folder with no recording or several runs, or not a
            regular file.
    """
    path = Path(path)
    try:
        os.stat(path)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise RecordingError(f"{path} is a symlink loop: nothing to read") from None
    if path.is_dir():
        candidates = sorted(p for p in path.iterdir() if p.name.endswith(EXTENSION) and p.is_file() and not p.is_symlink())
        runs: dict[str, list[tuple[int, Path]]] = {}
        for candidate in candidates:
            run, index = _run_of(candidate)
            runs.setdefault(run, []).append((index, candidate))
        if not runs:
            raise RecordingError(f"{path} holds no .mcap recording")
        if len(runs) > 1:
            names = ", ".join(sorted(runs)[:5]) + (", …" if len(runs) > 5 else "")
            raise RecordingError(f"{path} holds {len(runs)} runs ({names}): name one of its files")
        return [p for _, p in sorted(next(iter(runs.values())))]
    if not path.exists() and not path.is_symlink():
        raise RecordingError(f"cannot open {path}: No such file or directory")
    try:
        target = path.resolve()  # latest.mcap → the run's file, whose siblings are the run
    except (OSError, RuntimeError) as error:  # a loop made between the check and here
        raise RecordingError(f"cannot resolve {path}: {error}") from None
    open_regular(target).close()  # refuses a FIFO or a device before anything else looks at it
    metadata = read_metadata(target)
    run = metadata.get("run", "")
    if not run:
        return [target]
    found: list[tuple[int, Path]] = []
    for candidate in sorted(target.parent.glob(glob.escape(run) + "*" + EXTENSION)):
        if candidate.name != split_file_name(run, 0) and split_run_name(candidate.name) is None:
            continue
        if candidate.is_symlink() or not candidate.is_file():
            continue
        other = read_metadata(candidate) if candidate != target else metadata
        if other.get("run") == run and other.get("node", "") == metadata.get("node", ""):
            try:
                found.append((int(other.get("split_index", "0")), candidate))
            except ValueError:
                continue
    return [p for _, p in sorted(found)] or [target]


def _digest(path: Path) -> str:
    digest = hashlib.sha256()
    with open_regular(path) as stream:
        while block := stream.read(1 << 20):
            digest.update(block)
    return digest.hexdigest()


def distinct_files(files: list[Path]) -> tuple[list[Path], list[str]]:
    """``files`` without those that take the place in their run of an earlier one (the same ``run`` and
    ``split_index`` in their metadata), and a note for each dropped: a copy (the same bytes) is read once; a
    different file claiming the same place is skipped (name it alone to read it). The one with the run's own
    file name (``split_file_name``) is kept. Files without a run in their metadata are all kept."""
    kept: list[Path] = []
    notes: list[str] = []
    places: dict[tuple[str, str], Path] = {}
    for path in files:
        metadata = read_metadata(path)
        run = metadata.get("run", "")
        if not run:
            kept.append(path)
            continue
        place = (run, metadata.get("split_index", "0"))
        first = places.get(place)
        if first is None:
            places[place] = path
            kept.append(path)
            continue
        try:
            canonical = path.name == split_file_name(run, int(place[1])) != first.name
        except ValueError:
            canonical = False
        if canonical:  # the file with the run's own name is the original, the other the copy
            kept[kept.index(first)] = places[place] = path
            first, path = path, first
        same = first.stat().st_size == path.stat().st_size and _digest(first) == _digest(path)
        if same:
            notes.append(f"{path.name} is a copy of {first.name} (the same bytes): read once")
        else:
            notes.append(
                f"{path.name} claims split_index {place[1]} of run {run}, as {first.name} does, with other "
                "content: skipped (name it alone to read it)"
            )
    for run in sorted({run for run, _ in places}):  # a file of the run not there: its time is not in the reading
        indices = {int(index) for r, index in places if r == run and index.isdigit()}
        missing = sorted(set(range(max(indices, default=-1) + 1)) - indices)
        if missing:
            names = ", ".join(split_file_name(run, k) for k in missing[:5]) + (", …" if len(missing) > 5 else "")
            notes.append(f"run {run}: {len(missing)} of its files missing ({names}): the time they recorded is not read")
    return kept, notes
