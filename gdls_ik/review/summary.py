"""The review's printed summary of one recording, the side-by-side table of ``--compare``, and the demo's short
table (:func:`run_table`).

A run's summary is its head (:func:`summary_head`: the file, the run, the topics, the metrics, the status) and
then the parts of :data:`RUN_PARTS` — each a titled list of lines from the analysis, printed as
``<label>  <line>`` and shown as a block of its own on the HTML page (:mod:`.html_page`). A new judgement of a
run joins the review by adding its function to :data:`RUN_PARTS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from gdls_ik.control.status import status_every
from gdls_ik.evaluation.table_format import COLUMNS
from gdls_ik.resolvers.methods import METHODS
from gdls_ik.review.analysis import Analysis
from gdls_ik.review.pose_tracking import pose_lines, reviewed_pose


@dataclass(frozen=True)
class Part:
    """A titled part of a run's review: ``label`` prefixes each printed line, ``title`` heads its HTML block."""

    label: str
    title: str
    lines: tuple[str, ...]

    def text(self) -> str:
        return "\n".join(f"{self.label:<10} {line}" for line in self.lines)


def notes_part(analysis: Analysis) -> Part | None:
    """What the reader skipped and what the analysis noted (caveats, metadata disagreeing with the messages)."""
    notes = (*analysis.recording.problems, *analysis.notes)
    return Part("note", "Notes", tuple(notes)) if notes else None


def pose_part(analysis: Analysis) -> Part | None:
    """How each pose target was tracked (:mod:`.pose_tracking`), for a run that had pose targets."""
    review = reviewed_pose(analysis)
    return None if review is None else Part("pose", "Pose targets", tuple(pose_lines(review)))


#: The parts after a run's summary head, in order: each gives its :class:`Part` for a run, or None when it has
#: nothing to say about it.
RUN_PARTS: tuple[Callable[[Analysis], Part | None], ...] = (notes_part, pose_part)


def run_parts(analysis: Analysis) -> list[Part]:
    """The parts of :data:`RUN_PARTS` that have something to say about ``analysis``."""
    return [part for make in RUN_PARTS if (part := make(analysis)) is not None]


def _parameters(analysis: Analysis) -> str:
    p = analysis.parameters
    if not p:
        return "unknown (no ik_parameters metadata)"
    method = METHODS.get(str(p.get("method")))
    keys = method.parameters if method is not None else ()  # only what the method reads: pinv shows none
    shown = ", ".join(f"{k} {p[k]:g}" if isinstance(p[k], (int, float)) else f"{k} {p[k]}" for k in keys if k in p)
    extra = ", ".join(f"{k} {p[k]:g}" for k in ("max_joint_velocity", "rate_hz") if isinstance(p.get(k), (int, float)))
    name = str(p.get("method", "?"))
    return f"{name} ({shown}); {extra}" if shown else f"{name}; {extra}"


def summary_text(analysis: Analysis) -> str:
    """The printed summary of a run: its head (:func:`summary_head`) and its parts (:data:`RUN_PARTS`)."""
    return "\n".join([summary_head(analysis), *(part.text() for part in run_parts(analysis))])


def summary_head(analysis: Analysis) -> str:
    """File, run, topics and rates, q̇, status codes, tracking error, stale commands, parameter changes."""
    rec = analysis.recording
    meta = rec.metadata
    skipped = [d for d in rec.damage if not d.torn]
    state = "complete" if rec.complete else "TRUNCATED (no footer: the writer did not finish; read up to the tear)"
    if skipped:
        state = f"DAMAGED ({len(skipped)} part(s) failed their checks and were skipped, see notes); " + (
            "ends with its footer" if rec.complete else state
        )
    if len(rec.files) > 1:
        state += f"; a run of {len(rec.files)} files ({rec.files[0].name} … {rec.files[-1].name})"
    lines = [
        f"recording  {rec.path}",
        f"file       {state}; profile {rec.profile or '?'}, written by {rec.library or '?'}",
        f"robot      {meta.get('robot', '?')}; trajectory {meta.get('trajectory') or '—'}; started {meta.get('started_at', '?')}",
        f"ik_node    {_parameters(analysis)}",
        f"duration   {analysis.duration:.3f} s (first to last message)",
        "",
        f"{'topic':<28} {'type':<36} {'count':>7} {'rate Hz':>9}",
    ]
    for t in analysis.topics:
        lines.append(f"{t.name:<28} {t.type:<36} {t.count:>7} {t.rate_hz:>9.1f}")
    lines.append("")
    m = analysis.metrics
    if m is not None:
        lines += [
            f"peak ‖q̇‖   {m.peak_joint_velocity:.3f} rad/s (Δ = {analysis.max_joint_velocity:g}); "
            f"above Δ for {m.time_above_limit:.2f} s",
            f"‖ė_x‖      peak {m.peak_cartesian_error:.4f}, ∫‖ė_x‖dt {m.integral_cartesian_error:.4f}; "
            f"damped for {m.time_damped:.2f} s",
            f"peak q̈     {m.peak_joint_acceleration:.3g} rad/s² (largest jump of a joint's q̇ between cycles / receive-time gap)",
        ]
        if analysis.trace is not None and len(analysis.trace.error_times):
            lines.append(
                f"tracking   max {m.max_position_error_mm:.2f} mm / {m.max_orientation_error:.4f} rad, "
                f"final {m.final_position_error_mm:.3f} mm / {m.final_orientation_error:.2g} rad — {analysis.tracking}"
            )
        else:
            lines.append("tracking   not recomputed (no joint states with the model's joints, or no reference)")
    else:
        lines.append("no per-cycle series (see notes)")
    if analysis.status_time:
        total = sum(analysis.status_time.values())
        parts = ", ".join(f"{k} {v:.2f} s ({100 * v / total:.0f} %)" for k, v in analysis.status_time.items())
        lines.append(f"status     {parts}")
    else:
        lines.append("status     no ik_node status recorded")
    if analysis.stale_events:
        events = "; ".join(
            f"at {s:.2f} s for {d:.3f} s" + (" (before the first twist)" if s < 0 else "") for s, d in analysis.stale_events[:10]
        )
        shown = min(10, len(analysis.stale_events))
        more = f" (+{analysis.stale_count - shown} more)" if analysis.stale_count > shown else ""
        lines.append(f"stale      {analysis.stale_count} STALE_COMMAND episode(s): {events}{more}")
    else:
        lines.append("stale      no STALE_COMMAND episode")
    if analysis.command_gaps:
        gaps = "; ".join(f"at {s:.2f} s ({d * 1000:.0f} ms)" for s, d in analysis.command_gaps[:10])
        more = f" (+{analysis.gap_count - 10} more)" if analysis.gap_count > 10 else ""
        lines.append(f"gaps       {analysis.gap_count} twist gap(s) > command_timeout: {gaps}{more}")
    if analysis.parameter_changes:
        lines.append(
            f"params     {len(analysis.parameter_changes)} change(s) at run time: " + "; ".join(analysis.parameter_changes[:8])
        )
    return "\n".join(lines)


def compare_text(a: Analysis, b: Analysis, label_a: str, label_b: str) -> str:
    """The study's metrics of two runs side by side."""
    lines = [f"{'metric':<18} {label_a:>22} {label_b:>22}"]
    rows = [x.table_row() if x.metrics is not None else None for x in (a, b)]
    for header, key, fmt in COLUMNS:
        values = [fmt.format(row[key]) if row else "—" for row in rows]
        lines.append(f"{header:<18} {values[0]:>22} {values[1]:>22}")
    return "\n".join(lines)


def twist_span(analysis: Analysis) -> float:
    """First to last commanded twist (s), i.e. how long the trajectory ran; 0 without twists."""
    for kind in ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"):  # the twist topic analyse() uses
        for topic in analysis.topics:
            if topic.type == kind and topic.count:
                return topic.span
    return 0.0


def run_table(analysis: Analysis) -> str:
    """The demo's few numbers: message and cycle counts, then one table row of peak ‖q̇‖, max and final position
    error, time damped, time velocity-limited and min σ_min (NaN where the recording does not tell)."""
    m = analysis.metrics
    nan = float("nan")
    peak, damped = (m.peak_joint_velocity, m.time_damped) if m else (nan, nan)
    tracked = m is not None and analysis.trace is not None and len(analysis.trace.error_times) > 0
    max_error, final_error = (m.max_position_error_mm, m.final_position_error_mm) if m and tracked else (nan, nan)
    codes = ", ".join(f"{k} {v}" for k, v in analysis.status_counts.items()) or "none recorded"
    span = twist_span(analysis)
    over = f" over {span:.2f} s of twists" if span > 0 else ""  # a pose run sends none
    return "\n".join(
        [
            f"{sum(t.count for t in analysis.topics)} messages: " + ", ".join(f"{t.name} {t.count}" for t in analysis.topics),
            f"{_cycle_line(analysis)}{over}; status: {codes}",
            "",
            "| peak ‖q̇‖ rad/s | max position error mm | final position error mm | time damped s | time velocity-limited s "
            "| min σ_min |",
            "|---|---|---|---|---|---|",
            f"| {peak:.3f} | {max_error:.2f} | {final_error:.3f} | {damped:.2f} "
            f"| {analysis.status_time.get('VELOCITY_LIMITED', 0.0):.2f} | {analysis.min_sigma:.4f} |",
        ]
    )


def _cycle_line(analysis: Analysis) -> str:
    """How many cycles: one status a cycle, or with status_decimation the cycles of the trace (the commands')."""
    statuses = sum(analysis.status_counts.values())
    every = status_every(analysis.parameters)
    if every > 1 and analysis.trace is not None:
        return f"{len(analysis.trace.times)} cycles ({statuses} status messages: status_decimation {every})"
    return f"{statuses} cycles"
