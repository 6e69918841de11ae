"""ament_python package gdls_ik: `colcon build` on a ROS 2 install, `pip install -e .` in a venv.

The numerical kernel ``gdls_ik.native._kernel`` (C++17 on Eigen, bound with pybind11; sources in
``gdls_ik/native/``) is required: a machine without a C++17 compiler, pybind11 or Eigen's headers fails here,
at build time, with the reason. pip gets pybind11 and Eigen (the ``cmeel-eigen`` wheel) from pyproject.toml's
[build-system]; ``colcon build`` uses the interpreter's own (requirements.txt). ``GDLS_IK_EXTRA_FLAGS`` (space
separated) adds compile and link flags: ``make sanitize`` builds with AddressSanitizer + UBSan through it.
"""

import os
import shutil
import sys
import sysconfig
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "gdls_ik"
HERE = Path(__file__).parent


def config_files() -> list[tuple[str, list[str]]]:
    """Every file under config/, installed to share/gdls_ik/config/ keeping sub-folders."""
    groups: dict[str, list[str]] = {}
    for path in sorted((HERE / "config").rglob("*")):
        if path.is_file():
            rel = path.relative_to(HERE)
            groups.setdefault(f"share/{PACKAGE}/{rel.parent.as_posix()}", []).append(rel.as_posix())
    return sorted(groups.items())


def eigen_include() -> str:
    """Eigen's headers: the cmeel-eigen wheel (``<prefix>/cmeel.prefix/include/eigen3``) or the system's."""
    roots = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path}
    candidates = [Path(root) / "cmeel.prefix" / "include" / "eigen3" for root in sorted(r for r in roots if r)]
    candidates += [Path("/usr/include/eigen3"), Path("/usr/local/include/eigen3")]
    for path in candidates:
        if (path / "Eigen" / "Dense").is_file():
            return str(path)
    raise SystemExit(
        "gdls_ik: Eigen's headers were not found (looked in " + ", ".join(map(str, candidates)) + "); "
        "`pip install cmeel-eigen==3.4.1` (requirements.txt) or install libeigen3-dev"
    )


def check_compiler() -> None:
    """The C and C++ compilers setuptools will call (``CC``, ``CXX``, else Python's own) are there: without one
    the build would fail later with setuptools' bare ``command 'g++' failed``."""
    for variable in ("CC", "CXX"):
        command = (os.environ.get(variable) or sysconfig.get_config_var(variable) or "").split()
        if command and shutil.which(command[0]) is None:
            raise SystemExit(
                f"gdls_ik: the compiled kernel needs a C++17 compiler, and {variable} = {command[0]!r} was not found: "
                "install one (Debian/Ubuntu: `apt install g++`, as the ROS 2 install needs it too) or set CC and CXX"
            )


def kernel_extension() -> list[object]:
    """The kernel, C++17, -O3 (no -ffast-math: the rcond guard and the laws' NaN handling need IEEE arithmetic)."""
    check_compiler()
    try:
        from pybind11.setup_helpers import Pybind11Extension
    except ImportError:
        raise SystemExit("gdls_ik: pybind11 is needed to build gdls_ik.native._kernel: `pip install pybind11==3.1.0`") from None
    extra = os.environ.get("GDLS_IK_EXTRA_FLAGS", "").split()
    native = "gdls_ik/native"
    return [
        Pybind11Extension(
            "gdls_ik.native._kernel",
            [f"{native}/kernel.cpp"],
            include_dirs=[eigen_include()],
            cxx_std=17,
            extra_compile_args=[
                "-O3",
                "-fvisibility=hidden",
                "-Wno-maybe-uninitialized",
                *extra,
            ],  # the warning: from inside Eigen (GCC 12)
            extra_link_args=extra,
        ),
        # a node's shutdown watchdog (gdls_ik.ros.runtime): a thread that ends the process without the GIL
        Pybind11Extension(
            "gdls_ik.native._exit_after",
            [f"{native}/exit_after.cpp"],
            cxx_std=17,
            extra_compile_args=["-O2", "-fvisibility=hidden", *extra],
            extra_link_args=extra,
        ),
    ]


# The same executables under the ros2 run name and a gdls- prefixed venv name.
ENTRY_POINTS = {
    "ik_node": "gdls_ik.ros.ik_node:main",
    "sim_arm": "gdls_ik.ros.sim_arm:main",
    "twist_player": "gdls_ik.ros.twist_player:main",
    "tune": "gdls_ik.tuning.cli:main",
    "study": "gdls_ik.study.cli:main",
    "review": "gdls_ik.review.cli:main",
    "demo": "gdls_ik.ros.demo:main",
    "compare": "gdls_ik.study.compare:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", ["launch/gdls_ik.launch.py"]),
        *config_files(),
    ],
    package_data={PACKAGE: ["py.typed", "schema/parameters.yaml", "native/_kernel.pyi"]},
    ext_modules=kernel_extension(),
    # What the core imports (test/test_dependencies.py compares this with the imports); rclpy and the ROS
    # message packages come from the ROS install (package.xml), not from pip.
    install_requires=[
        "setuptools",
        "numpy",
        "scipy",
        "pyyaml",
        "ruamel.yaml",  # the comment-preserving merge of tuned values (gdls_ik.presets.params_file)
        "pin",
        "pygad",
        "mcap",
        "mcap-ros2-support",
        "foxglove-sdk",  # the recording's writer (gdls_ik.recording.file_writer): mcap-rust
        "lz4",  # the review reads and checks chunks itself (gdls_ik.recording.reader)
        "zstandard",
        "matplotlib",
    ],
    zip_safe=False,
    maintainer="gdls_ik maintainers",
    maintainer_email="maintainers@gdls-ik.invalid",
    description="Singularity-robust velocity IK: Gaussian damped least squares tuned by a GA.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [f"{name}={target}" for name, target in ENTRY_POINTS.items()]
        + [f"gdls-{name.replace('_', '-')}={target}" for name, target in ENTRY_POINTS.items()],
    },
)
