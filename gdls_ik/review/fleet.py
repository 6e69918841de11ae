"""A folder of recordings as a fleet: every run in it reviewed, one row a run, in parallel, in constant memory per run.

The runs are found with the recording package's run discovery (:func:`gdls_ik.recording.reader.run_files` from
each regular ``.mcap`` file of the folder: a split run's files are one run, a symlink such as ``latest.mcap``
is not a run of its own; a copy of a file, or a file claiming its place in its run, is left out with a note, as
in a single review: :func:`find_runs`). Each run is reviewed by :func:`gdls_ik.review.analysis.analyse` — the same
streaming analysis as a single review, so a run's memory does not grow with its length — in a worker
process (``jobs`` of them, default the CPU count), which hands back only its :class:`FleetRow` (and, for the
HTML page, its summary text and the paths of the figures it drew: :class:`FleetRun`). A run that cannot be
read is a row with its reason, the others go on.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, fields
from functools import partial
from pathlib import Path

from gdls_ik.recording.runs import distinct_files  # not in review.source (another's file): the one copy check
from gdls_ik.resolvers.methods import METHODS
from gdls_ik.review.analysis import Analysis, analyse
from gdls_ik.review.report import draw_run
from gdls_ik.review.source import EXTENSION, RecordingError, run_files
from gdls_ik.review.summary import Part, run_parts, summary_head
from gdls_ik.worker_processes import process_pool

NAN = float("nan")


@dataclass(frozen=True)
class FleetRow:
    """One run's line of the fleet table (times in s; NaN where the recording does not tell).

    Attributes:
        run: the run's name (its first file's stem); ``files``: how many files it spans.
        robot, started: from the metadata; ``duration``: first to last message.
        method, parameters: the resolver and the values it reads (``lambda_max 0.18, epsilon 0.34``).
        near_singular: time with σ_min below :data:`gdls_ik.review.cycles.NEAR_SINGULAR`.
        damped: time damped (solved cycles with λ above the method's threshold).
        velocity_limited: time in status VELOCITY_LIMITED.
        peak_qdot: peak ‖q̇‖ (rad/s); ``peak_qddot``: peak q̈ (rad/s²).
        tracking_mm: max ‖p_d − p‖ (mm), NaN without a tracking reference; ``reference``: which one.
        damaged: parts of the files skipped as damaged; ``torn``: a file ends without its footer.
        notes: caveats and disagreements noted by the review; ``error``: why the run could not be reviewed.
    """

    run: str
    files: int
    robot: str = ""
    started: str = ""
    duration: float = NAN
    method: str = ""
    parameters: str = ""
    near_singular: float = NAN
    damped: float = NAN
    velocity_limited: float = NAN
    peak_qdot: float = NAN
    peak_qddot: float = NAN
    tracking_mm: float = NAN
    reference: str = ""
    damaged: int = 0
    torn: bool = False
    notes: int = 0
    error: str = ""

    @classmethod
    def of(cls, analysis: Analysis) -> FleetRow:
        """The row of one run's review."""
        rec, m, p = analysis.recording, analysis.metrics, analysis.parameters
        method = str(p.get("method", ""))
        keys = METHODS[method].parameters if method in METHODS else ()
        shown = ", ".join(f"{k} {p[k]:.4g}" if isinstance(p[k], float) else f"{k} {p[k]}" for k in keys if k in p)
        tracked = m is not None and analysis.trace is not None and len(analysis.trace.error_times) > 0
        reference = ""
        if tracked:
            reference = (
                analysis.trajectory.name if analysis.trajectory is not None and "reference" in analysis.tracking else "twists"
            )
        return cls(
            run=rec.files[0].stem if rec.files else rec.path.stem,
            files=len(rec.files),
            robot=rec.metadata.get("robot", ""),
            started=rec.metadata.get("started_at", ""),
            duration=analysis.duration,
            method=method,
            parameters=shown,
            near_singular=analysis.time_near_singular,
            damped=m.time_damped if m is not None else NAN,
            velocity_limited=analysis.status_time.get("VELOCITY_LIMITED", 0.0) if analysis.status_counts else NAN,
            peak_qdot=m.peak_joint_velocity if m is not None else NAN,
            peak_qddot=m.peak_joint_acceleration if m is not None else NAN,
            tracking_mm=m.max_position_error_mm if m is not None and tracked else NAN,
            reference=reference,
            damaged=sum(1 for d in rec.damage if not d.torn),
            torn=not rec.complete,
            notes=len(rec.problems) + len(analysis.notes),
        )

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


COLUMNS = tuple(f.name for f in fields(FleetRow))


def fleet_runs(folder: Path) -> list[list[Path]]:
    """The runs in ``folder``, each as its files in order (see the module docstring), by first file name;
    copies read once (:func:`find_runs`).

    Raises:
        RecordingError: ``folder`` is not a readable folder.
    """
    return find_runs(folder)[0]


def find_runs(folder: Path) -> tuple[list[list[Path]], list[str]]:
    """The runs in ``folder`` (as :func:`fleet_runs`) and a note for each file left out: a file taking the place
    in its run of another one (a copy, or a file claiming the same ``split_index``), told apart as the single
    review does (:func:`gdls_ik.recording.runs.distinct_files`), and each run once however many of its files
    name it.

    Raises:
        RecordingError: ``folder`` is not a readable folder.
    """
    try:
        entries = sorted(folder.iterdir())
    except OSError as error:
        raise RecordingError(f"cannot list {folder}: {error.strerror or error}") from None
    runs: list[list[Path]] = []
    named: list[list[Path]] = []
    taken: set[Path] = set()
    for listed in entries:
        if not listed.name.endswith(EXTENSION) or listed.is_symlink() or not listed.is_file():
            continue
        entry = listed.resolve()  # as run_files names a run's files: a relative folder's entries are the same paths
        if entry in taken:
            continue
        try:
            files = run_files(entry)
        except RecordingError:
            files = [entry]  # unreadable: its row will say why
        taken.update(files)
        runs.append(files)
        named.append([*files, entry])  # an entry its run's files leave out (a copy under another name): noted
    every = list(dict.fromkeys(path for files in named for path in files))
    try:
        kept, notes = distinct_files(every)
    except (OSError, RecordingError):  # a file gone or unreadable meanwhile: its row will say why
        kept, notes = every, []
    left = set(kept)
    distinct: list[list[Path]] = []
    for files in runs:
        files = [path for path in files if path in left]
        left.difference_update(files)
        if files:
            distinct.append(files)
    return distinct, notes


@dataclass(frozen=True)
class FleetRun:
    """A run of the fleet reviewed: its row and, when its page was asked for, its summary head, its parts
    (:data:`gdls_ik.review.summary.RUN_PARTS`) and the figures drawn (:func:`gdls_ik.review.report.draw_run`)."""

    row: FleetRow
    summary: str = ""
    parts: tuple[Part, ...] = ()
    figures: tuple[Path, ...] = ()


def _review(files: list[Path], figures_dir: Path | None = None, page: bool = False) -> FleetRun:
    """A worker's job: one run reviewed; only its row (and, with ``page``, its text and figures' paths, its
    figures drawn into ``figures_dir/<run>/``) returned."""
    try:
        analysis = analyse(files[0])
        row = FleetRow.of(analysis)
        if not page:
            return FleetRun(row)
        drawn = () if figures_dir is None else tuple(draw_run(analysis, figures_dir / row.run, row.run))
        return FleetRun(row, summary_head(analysis), tuple(run_parts(analysis)), drawn)
    except RecordingError as error:
        return FleetRun(FleetRow(files[0].stem, len(files), error=str(error)))
    except Exception as error:  # noqa: BLE001 - one run's failure is its row's, not the fleet's: said, not hidden
        return FleetRun(FleetRow(files[0].stem, len(files), error=f"the review failed: {type(error).__name__}: {error}"))


def review_runs(
    folder: str | Path,
    jobs: int | None = None,
    *,
    pages: bool = False,
    figures_dir: Path | None = None,
    runs: list[list[Path]] | None = None,
) -> list[FleetRun]:
    """Every run in ``folder``, in the order of :func:`fleet_runs`, reviewed by ``jobs`` processes (default the
    CPU count; 1: in this process); with ``pages``, each with its page's text, and with ``figures_dir`` too its
    figures drawn there. ``runs``: the folder's runs if the caller has found them already (:func:`find_runs`).

    Raises:
        RecordingError: not a readable folder, or no recording in it.
    """
    folder = Path(folder)
    if runs is None:
        runs = fleet_runs(folder)
    if not runs:
        raise RecordingError(f"{folder} holds no .mcap recording")
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(runs)))
    job = partial(_review, figures_dir=figures_dir, page=pages)
    if jobs == 1:
        return [job(files) for files in runs]
    # the largest runs first, so that a long run started last does not leave the other workers idle at the end
    order = sorted(range(len(runs)), key=lambda i: -_size(runs[i]))
    reviewed: list[FleetRun | None] = [None] * len(runs)
    try:
        with process_pool(jobs, (__name__,)) as pool:  # workers forked from a server that imported the review
            for i, run in zip(order, pool.map(job, [runs[i] for i in order]), strict=True):
                reviewed[i] = run
    except BrokenProcessPool as error:  # a worker died (a crash in a library): the runs it left say so
        died = f"its review's worker process died ({error})"
        reviewed = [
            run or FleetRun(FleetRow(files[0].stem, len(files), error=died)) for run, files in zip(reviewed, runs, strict=True)
        ]
    return [run for run in reviewed if run is not None]


def _size(files: list[Path]) -> int:
    """Bytes of a run's files (0 for one that cannot be read: its row says why)."""
    try:
        return sum(path.stat().st_size for path in files)
    except OSError:
        return 0


def review_fleet(folder: str | Path, jobs: int | None = None) -> list[FleetRow]:
    """The row of every run in ``folder`` (:func:`review_runs`).

    Raises:
        RecordingError: not a readable folder, or no recording in it.
    """
    return [run.row for run in review_runs(folder, jobs)]


def sort_rows(rows: Sequence[FleetRow], column: str) -> list[FleetRow]:
    """``rows`` by ``column`` (ascending; ``-column``: descending), rows without a value last.

    Raises:
        ValueError: no such column.
    """
    descending = column.startswith("-")
    name = column.removeprefix("-")
    if name not in COLUMNS:
        raise ValueError(f"no column {name!r}; one of {', '.join(COLUMNS)}")

    def missing(row: FleetRow) -> bool:
        value = getattr(row, name)
        return value == "" or (isinstance(value, float) and math.isnan(value))

    present = sorted((r for r in rows if not missing(r)), key=lambda r: getattr(r, name), reverse=descending)
    return present + [r for r in rows if missing(r)]
