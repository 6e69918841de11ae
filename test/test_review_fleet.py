"""A folder of runs reviewed as a fleet: one row a run, equal to the single review of the same files.

The folder holds what a site's recordings folder does: a run ik_node split into several files (the real nodes
over DDS, ``recording.max_file_size`` small), contract recordings of two methods, a torn copy, a file that is no
recording, and the ``latest.mcap`` symlink.
"""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("gdls_ik.ros.ik_node")

from recording_helpers import write_gdls_and_dls_runs
from ros_support import next_domain_id, ros_env

from gdls_ik.review import review_recording
from gdls_ik.review.cli import main as review_main
from gdls_ik.review.fleet import fleet_runs, review_fleet
from gdls_ik.ros.processes import ros_args, stop_processes
from gdls_ik.trajectories.trajectory import load_trajectory

pytestmark = pytest.mark.ros  # every test shares a run of the real nodes


def split_run(folder: Path) -> None:
    """ik_node, sim_arm and twist_player on irb2000_1, ik_node starting a new file every 100 kB."""
    trajectory = load_trajectory("irb2000_1")
    env = ros_env(next_domain_id())
    parameters = {
        "ik_node": {
            "robot": trajectory.robot,
            "method": "gdls",
            "lambda_max": 0.3,
            "epsilon": 0.3,
            "max_joint_velocity": 0.8,
            "recording.folder": str(folder),
            "recording.trajectory": trajectory.name,
            "recording.max_file_size": 100_000,
        },
        "sim_arm": {"robot": trajectory.robot, "initial_positions": list(trajectory.q0)},
        "twist_player": {"trajectory": trajectory.name, "exit_when_done": True},
    }
    log = (folder.parent / "nodes.log").open("wb")
    processes = {
        node: subprocess.Popen(
            [sys.executable, "-m", f"gdls_ik.ros.{node}", *ros_args((), values)], stdout=log, stderr=subprocess.STDOUT, env=env
        )
        for node, values in parameters.items()
    }
    try:
        processes["twist_player"].wait(timeout=60)
    finally:
        codes = stop_processes(processes)
    assert codes["ik_node"] == 0, (folder.parent / "nodes.log").read_text()[-2000:]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fleet") / "recordings"
    folder.mkdir()
    split_run(folder)
    write_gdls_and_dls_runs(folder, "gdls_contract", "dls_contract", torn=("gdls_contract", "torn_contract"))
    (folder / "latest.mcap").symlink_to(sorted(folder.glob("irb2000_*.mcap"))[-1].name)
    return folder


def test_a_split_run_is_one_run_and_every_file_is_in_one(fleet):
    runs = fleet_runs(fleet)
    files = sorted(p.name for p in fleet.glob("*.mcap") if not p.is_symlink())
    assert sorted(p.name for run in runs for p in run) == files  # latest.mcap is no run of its own
    split = [run for run in runs if len(run) > 1]
    assert len(split) == 1 and len(split[0]) >= 3, [len(r) for r in runs]
    assert len(runs) == len(files) - len(split[0]) + 1


def test_the_fleet_rows_equal_the_single_reviews(fleet):
    rows = review_fleet(fleet, jobs=2)
    runs = fleet_runs(fleet)
    assert [row.run for row in rows] == [run[0].stem for run in runs]
    for row, run in zip(rows, runs, strict=True):
        if run[0].name == "notes.mcap":
            assert "not an MCAP file" in row.error and math.isnan(row.peak_qdot)
            continue
        assert not row.error
        (single,) = review_recording(run[-1], draw_figures=False).analyses  # any file of a run names it all
        m = single.metrics
        assert row.files == len(single.recording.files) == len(run)
        assert row.robot == "irb2000" and row.method == single.parameters["method"]
        assert row.duration == single.duration
        assert row.peak_qdot == m.peak_joint_velocity and row.peak_qddot == m.peak_joint_acceleration
        assert row.damped == m.time_damped and row.tracking_mm == m.max_position_error_mm
        assert row.velocity_limited == single.status_time.get("VELOCITY_LIMITED", 0.0)
        assert row.near_singular == single.time_near_singular and 0 < row.near_singular < single.duration
        assert row.torn == (not single.recording.complete)
        assert row.notes == len(single.recording.problems) + len(single.notes)
    by_name = {row.run: row for row in rows}
    assert by_name["torn_contract"].torn and not by_name["gdls_contract"].torn
    assert by_name["gdls_contract"].parameters == "lambda_max 0.09, epsilon 0.037"
    assert by_name["dls_contract"].tracking_mm == pytest.approx(52.04, abs=0.01)  # the rollout's (test_study's table)


def test_the_cli_prints_sorts_and_writes_csv_and_a_screen_sized_figure(fleet, tmp_path, capsys, monkeypatch):
    from gdls_ik.review import cli
    from gdls_ik.review import fleet as fleet_module

    table = tmp_path / "fleet.csv"
    out = tmp_path / "figures"
    found: list[Path] = []  # the folder's runs are found once (every file's metadata read, copies hashed)
    find_runs = fleet_module.find_runs

    def counted(folder: Path):
        found.append(folder)
        return find_runs(folder)

    monkeypatch.setattr(fleet_module, "find_runs", counted)
    monkeypatch.setattr(cli, "find_runs", counted)
    assert review_main([str(fleet), "--sort=-peak_qdot", "--csv", str(table), "--jobs", "2", "--out", str(out)]) == 0
    assert found == [fleet]
    text = capsys.readouterr().out
    assert "5 run(s), 4 reviewed, 1 unreadable" in text and "error  notes:" in text
    with table.open() as stream:
        written = list(csv.DictReader(stream))
    peaks = [float(r["peak_qdot"]) for r in written if r["peak_qdot"]]
    assert len(written) == 5 and peaks == sorted(peaks, reverse=True) and written[-1]["run"] == "notes"
    from PIL import Image

    with Image.open(out / "fleet.png") as image:
        assert image.size == (1200, 750)


def test_an_unknown_sort_column_is_refused_before_any_run_is_read(fleet, capsys):
    with pytest.raises(SystemExit) as stop:
        review_main([str(fleet), "--sort", "no_such_column"])
    assert stop.value.code == 2 and "no column 'no_such_column'" in capsys.readouterr().err


def test_a_folder_of_one_run_is_reviewed_as_that_run(fleet, tmp_path, capsys):
    single = tmp_path / "one"
    single.mkdir()
    (single / "run.mcap").write_bytes((fleet / "dls_contract.mcap").read_bytes())
    assert review_main([str(single), "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"recording  {single}") and "52.04 mm" in out and "run(s)" not in out


def test_a_worker_that_dies_leaves_each_unreviewed_run_a_row_that_says_so(fleet, monkeypatch):
    """A worker process that dies (a crash in a library) fails no other work: every run it left is a row
    whose error says its worker died, and the table still has a row a run."""
    from concurrent.futures import ProcessPoolExecutor

    from gdls_ik.review import fleet as fleet_module

    def dying_pool(workers: int, preload=()):  # type: ignore[no-untyped-def]
        return ProcessPoolExecutor(max_workers=workers, initializer=os._exit, initargs=(3,))

    monkeypatch.setattr(fleet_module, "process_pool", dying_pool)
    rows = review_fleet(fleet, jobs=2)
    assert len(rows) == len(fleet_runs(fleet)) >= 2
    assert all(row.error and "worker process died" in row.error for row in rows)


def test_a_folder_named_relative_to_the_working_directory_notes_no_file_a_copy_of_itself(fleet, monkeypatch):
    """``gdls-review .``: the listing's relative paths were not the resolved ones a run's files are named by, so
    every file was "a copy of" itself, each hashed twice."""
    from gdls_ik.review.fleet import find_runs

    absolute_runs, absolute_notes = find_runs(fleet)
    monkeypatch.chdir(fleet.parent)
    runs, notes = find_runs(Path(fleet.name))
    assert not any("is a copy of" in note for note in notes), notes
    assert notes == absolute_notes and [[p.name for p in run] for run in runs] == [[p.name for p in r] for r in absolute_runs]
