"""``gdls-tune``: outputs, bad input (exit 2, one line, file untouched), reproducibility, a SIGKILL mid-run, the table."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from gdls_ik.paths import config_dir
from gdls_ik.presets.params_file import read_provenance
from gdls_ik.resolvers.resolver import CDLS_SCOPES
from gdls_ik.tuning.cli import main

SMALL = ["--population", "40", "--generations", "20", "--quiet"]
OLD = "# keep me\nik_node:\n  ros__parameters:\n    method: dls\n    lambda_max: 0.09\n"
OLD += "sim_arm:\n  ros__parameters:\n    rate_hz: 100.0\n"


def _values(path: Path) -> dict:
    return yaml.safe_load(path.read_text())["ik_node"]["ros__parameters"]


def test_help_lists_the_options(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    for flag in ("--max-joint-velocity", "--sigma-range", "--objective", "--trajectory", "--bits", "--seed", "--out", "--table"):
        assert flag in text


def test_cdls_scope_choices_are_the_resolvers(tmp_path, capsys):
    assert main(["--method", "cdls", "--cdls-scope", "singular", "--dry-run", *SMALL]) == 0
    assert "cdls_scope = singular" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["--cdls-scope", "largest", "--dry-run", *SMALL])
    err = capsys.readouterr().err
    assert "invalid choice: 'largest'" in err and all(f"'{scope}'" in err for scope in CDLS_SCOPES)


def test_a_tune_writes_the_node_keys_and_provenance(tmp_path, capsys):
    out = tmp_path / "irb2000.yaml"
    out.write_text(OLD)
    code = main(
        ["--robot", "irb2000", "--max-joint-velocity", "0.8", "--seed", "1", "--sigma-range", "auto", "--out", str(out), *SMALL]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "lambda_max =" in printed and f"wrote {out}" in printed
    values = _values(out)
    assert list(values) == ["method", "lambda_max", "epsilon", "max_joint_velocity"]
    assert values["method"] == "gdls" and values["max_joint_velocity"] == 0.8
    assert 0.0 < values["lambda_max"] < 1.0 and 0.0 < values["epsilon"] <= 1.0
    text = out.read_text()
    assert "# keep me" in text and yaml.safe_load(text)["sim_arm"] == {"ros__parameters": {"rate_hz": 100.0}}
    provenance = read_provenance(out)
    assert provenance["robot"] == "irb2000" and provenance["seed"] == 1 and provenance["constraint_margin"] >= 0
    assert provenance["problem"]["sigma_range"][1] > 0.07 and provenance["ga"]["population"] == 40
    assert provenance["parameters"] == {k: values[k] for k in ("lambda_max", "epsilon")}


def test_same_seed_gives_identical_yaml_values(tmp_path):
    first, second = tmp_path / "a.yaml", tmp_path / "b.yaml"
    for path in (first, second):
        assert main(["--robot", "amtec", "--method", "mdls", "--seed", "3", "--out", str(path), *SMALL]) == 0
    assert yaml.safe_load(first.read_text()) == yaml.safe_load(second.read_text())
    strip = {"date", "run"}
    assert {k: v for k, v in read_provenance(first).items() if k not in strip} == {
        k: v for k, v in read_provenance(second).items() if k not in strip
    }


@pytest.mark.parametrize(
    ("arguments", "reason"),
    [
        (["--max-joint-velocity", "0"], "max_joint_velocity"),
        (["--max-joint-velocity", "-0.5"], "max_joint_velocity"),
        (["--max-joint-velocity", "0", "--sigma-range", "auto"], "max_joint_velocity"),
        (["--max-joint-velocity", "-0.5", "--sigma-range", "auto"], "max_joint_velocity"),
        (["--sigma-range", "0.07", "0"], "sigma_range"),
        (["--sigma-range", "0.1"], "sigma-range"),
        (["--robot", "no_such_robot"], "unknown robot"),
        (["--method", "pinv"], "invalid choice"),
        (["--bits", "1"], "bits"),
        (["--epsilon-bounds", "0.2", "0.1"], "epsilon"),
        (["--objective", "trajectory", "--trajectory", "no_such_trajectory"], "unknown trajectory"),
        (["--objective", "trajectory", "--trajectory", "amtec_1"], "amtec"),
        (["--max-joint-velocity"], "expected one argument"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_leaves_the_file(tmp_path, capsys, arguments, reason):
    out = tmp_path / "irb2000.yaml"
    out.write_text(OLD)
    stamp = out.stat().st_mtime_ns
    try:
        code = main(["--robot", "irb2000", "--out", str(out), *SMALL, *arguments])
    except SystemExit as stop:  # argparse's own errors
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and reason in err and err.startswith("gdls-tune: ")
    assert out.read_text() == OLD and out.stat().st_mtime_ns == stamp
    assert sorted(p.name for p in tmp_path.iterdir()) == ["irb2000.yaml"]


@pytest.mark.parametrize("kind", ["robot model", "not yaml", "missing folder", "a folder", "a folder nothing can be created in"])
def test_unusable_output_exits_2_before_tuning(tmp_path, capsys, monkeypatch, kind):
    out = tmp_path / "target.yaml"
    content = None
    if kind == "robot model":
        content = (config_dir() / "robots" / "irb2000.yaml").read_text()
    elif kind == "not yaml":
        content = "ik_node: [unclosed\n"
    elif kind == "missing folder":
        out = tmp_path / "missing" / "target.yaml"
    elif kind == "a folder":
        out.mkdir()
    else:  # /proc takes no new files, even as root (where os.access says yes to everything)
        out = Path("/proc/gdls_tune_test.yaml")
    if content is not None:
        out.write_text(content)
    tunes: list[object] = []

    def no_tune(*args: object, **kwargs: object) -> None:
        tunes.append(args)
        raise AssertionError("the tune ran before the output was checked")  # not a GdlsIkError: main lets it through

    monkeypatch.setattr("gdls_ik.tuning.cli.tune", no_tune)
    code = main(["--robot", "irb2000", "--out", str(out), "--quiet"])
    assert code == 2 and tunes == []  # refused before the tune
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    if content is not None:
        assert out.read_text() == content


def test_no_feasible_parameters_exits_1_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "irb2000.yaml"
    out.write_text(OLD)
    code = main(["--max-joint-velocity", "0.001", "--lambda-max-bounds", "0", "0.1", "--out", str(out), *SMALL])
    assert code == 1 and "not written" in capsys.readouterr().err
    assert out.read_text() == OLD


def test_sigkill_mid_run_leaves_the_old_file_intact(tmp_path):
    out = tmp_path / "irb2000.yaml"
    out.write_text(OLD)
    command = [sys.executable, "-m", "gdls_ik.tuning.cli", "--robot", "irb2000", "--out", str(out)]
    command += ["--generations", "100000", "--saturate", "100000"]  # runs until killed
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        line = process.stderr.readline()  # the progress bar's first line (every 10th generation on a pipe)
        assert "gen" in line and "best" in line, line
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == -signal.SIGKILL
    assert out.read_text() == OLD
    assert sorted(p.name for p in tmp_path.iterdir()) == ["irb2000.yaml"]


def test_console_script_runs_and_reports_bad_input(tmp_path):
    script = Path(sys.executable).with_name("gdls-tune")
    if not script.exists():
        pytest.skip("gdls-tune console script not installed in this environment")
    run = subprocess.run(
        [str(script), "--max-joint-velocity", "-1", "--out", str(tmp_path / "x.yaml")], capture_output=True, text=True
    )
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and not (tmp_path / "x.yaml").exists()


def test_table_mode_writes_robot_objective_method_entries(tmp_path, capsys):
    path = tmp_path / "tuned.yaml"
    code = main(["--table", str(path), "--robot", "irb2000", "--objective", "static", "--sigma-range", "auto", *SMALL])
    assert code == 0
    text = path.read_text()
    assert text.startswith("# Tuned parameters") and "gdls-tune --table" in text
    table = yaml.safe_load(text)
    entries = table["irb2000"]["static"]
    assert list(entries) == ["dls", "cdls", "mdls", "gdls", "nakamura", "sdls"]
    assert set(entries["gdls"]) >= {"lambda_max", "epsilon", "objective_value", "constraint_margin", "seed", "date"}
    assert set(entries["dls"]) & {"epsilon", "gamma_max"} == set() and "gamma_max" in entries["sdls"]
    assert entries["cdls"]["cdls_scope"] == "smallest"
    for entry in entries.values():
        assert entry["max_joint_velocity"] == 0.8 and entry["feasible"] is (entry["constraint_margin"] >= 0)


def test_ros_arguments_are_ignored(tmp_path):
    out = tmp_path / "p.yaml"
    assert main(["--method", "dls", "--out", str(out), *SMALL, "--ros-args", "-r", "__node:=tuner"]) == 0
    assert _values(out)["method"] == "dls"


def test_the_module_never_imports_rclpy():
    code = "import sys, gdls_ik.tuning.cli, gdls_ik.tuning; print('rclpy' in sys.modules)"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ}, check=True)
    assert run.stdout.strip() == "False"


@pytest.mark.parametrize("extra", [["--dry-run"], ["--out", "x.yaml"], ["--apply", "/ik_node"], ["--from-recording", "a.mcap"]])
def test_the_table_refuses_the_options_of_one_tune_instead_of_ignoring_them(tmp_path, capsys, extra):
    """--table with --dry-run wrote the table; with --from-recording, --holdout or --apply it ignored them."""
    path = tmp_path / "table.yaml"
    code = main(["--table", str(path), "--robot", "irb2000", *extra])
    assert code == 2 and not path.exists()
    assert "cannot go with it" in capsys.readouterr().err
