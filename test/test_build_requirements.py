"""A machine that cannot build the compiled kernel is told so when it builds, with what to install: there is no
slow pure-Python path to fall back to silently."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_a_missing_compiler_is_an_error_that_names_it_at_build_time():
    for variable in ("CC", "CXX"):
        env = dict(os.environ, **{variable: "/nonexistent/bin/cc-gone"})
        done = subprocess.run([sys.executable, "setup.py", "--version"], cwd=ROOT, env=env, capture_output=True, text=True)
        assert done.returncode != 0
        assert f"{variable} = '/nonexistent/bin/cc-gone' was not found" in done.stderr + done.stdout
        assert "C++17 compiler" in done.stderr + done.stdout


def test_with_the_compiler_setup_py_runs():
    done = subprocess.run([sys.executable, "setup.py", "--version"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip().splitlines()[-1] == "0.1.0", done.stderr
