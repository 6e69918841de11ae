# gdls_ik — `make demo` runs the main job, `make test` the tests. Both create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
# ament_index_python (as `ros2 run` uses it) finds the package through the venv prefix.
export AMENT_PREFIX_PATH := $(abspath $(VENV))
# A private DDS domain for anything this Makefile starts: never talk to other ROS graphs on the network.
export ROS_DOMAIN_ID ?= 77
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: venv native sanitize demo demo-tune test test-fast lint bench bench-node bench-flood clean

venv: $(STAMP)

# pip builds the kernel (gdls_ik/native/kernel.cpp: C++17, Eigen, pybind11 — requirements.txt) into the editable
# install; --no-build-isolation: with the venv's pinned pybind11 and cmeel-eigen.
$(STAMP): requirements.txt setup.py setup.cfg package.xml pyproject.toml $(wildcard gdls_ik/native/*.cpp)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

# Rebuild the kernel in place after editing gdls_ik/native/ (an editable install does not).
native: venv
	$(BIN)/python setup.py --quiet build_ext --inplace

# The compiled modules (the kernel, the exit watchdog) built with AddressSanitizer + UBSan (and float-cast-overflow,
# which -fsanitize=undefined leaves out in GCC) into build/sanitize (not the package's own build), then a fuzz of
# every entry point of both (test/fuzz_kernel.py) run against them; any finding exits non-zero.
SANITIZE := build/sanitize
sanitize: venv
	rm -rf $(SANITIZE) && mkdir -p $(SANITIZE)
	GDLS_IK_EXTRA_FLAGS="-fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer -g" \
		$(BIN)/python setup.py --quiet build_ext --build-lib $(SANITIZE)/lib --build-temp $(SANITIZE)/temp
	LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libubsan.so)" \
	ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
		$(BIN)/python test/fuzz_kernel.py --kernel $(SANITIZE)/lib

# The closed loop as separate processes over DDS (ik_node, sim_arm, twist_player), recorded to runs/*.mcap and
# reviewed (summary, figures in runs/<recording>_review/); runs/latest.mcap points at the newest recording.
demo: venv
	$(BIN)/gdls-demo --trajectory irb2000_1

# The loop a user runs on their own arm: teleop-like twists through the wrist singularity recorded, tuned from that
# recording, the running node updated, a second run recorded and the two compared (runs/demo_tune_<time>/).
demo-tune: venv
	$(BIN)/python -m gdls_ik.ros.demo_tune --folder runs/demo_tune_$$(date -u +%Y%m%dT%H%M%S)

# ruff (lint and format), and mypy (strict on the core; pyproject.toml [tool.mypy])
lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# pytest exits 5 when it collects nothing: make treats any non-zero exit as a failure.
test: venv lint
	$(BIN)/pytest -q

bench: venv
	$(BIN)/python bench/step.py

# ik_node at 1 kHz against a bare relay in the same run: twist->command latency, missed cycles, CPU.
bench-node: venv
	$(BIN)/python bench/node_latency.py

# Floods of twists, malformed and huge joint states from other processes: the cycle's gaps.
bench-flood: venv
	$(BIN)/python bench/flood.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache gdls_ik/native/_kernel*.so

# The fast subset: unit tests without ROS nodes, processes, colcon or the slowest (test/conftest.py marks them).
test-fast: venv
	$(BIN)/pytest -q -m "not ros and not slow"
