"""The recording format (docs/recording.md), defined once: names and versions (:mod:`~gdls_ik.recording.format`),
writing (:class:`~gdls_ik.recording.file_writer.RecordingFile` one file through the ``mcap`` project's Rust writer,
bound by the Foxglove SDK; :class:`~gdls_ik.recording.run.RunWriter` a run of files under a cap; ik_node's adapter,
which records on the cycle's thread, is :mod:`gdls_ik.ros.recorder`) and
reading (:mod:`~gdls_ik.recording.reader`; the review streams through its scan, tests read with
:func:`read_recording`).

Needs ``foxglove`` (``foxglove-sdk``: the writer), ``mcap`` (its record parsers and the CRC checks),
``mcap_ros2`` (the in-memory reader of any message type), ``zstandard``, ``lz4`` and numpy, not ROS;
of gdls_ik it imports only the one CDR decoder, :mod:`gdls_ik.messages.cdr` (the review's bulk field reader).
"""

from gdls_ik.recording.reader import Recording, RecordingError, read_recording

__all__ = ["Recording", "RecordingError", "read_recording"]
