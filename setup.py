"""ament_python package gdls_ik: `colcon build` on a ROS 2 install, `pip install -e .` in a venv.

The C extension ``gdls_ik._fast`` (the compiled single-configuration step) is optional: without a C
compiler, Python headers or numpy's headers the build still succeeds and the package runs on its numpy path
(``gdls_ik.resolvers.NATIVE`` is then False). pip gets numpy for the build from pyproject.toml's [build-system].
"""

import sys
from pathlib import Path

from setuptools import Extension, find_packages, setup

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


def native_extensions() -> list[Extension]:
    """The compiled step, built against the numpy headers of the build environment (targeting the numpy ≥ 1.22 ABI)."""
    try:
        import numpy
    except ImportError:
        print("gdls_ik: numpy is not importable at build time; skipping the C extension (numpy path only)", file=sys.stderr)
        return []
    native = "gdls_ik/native"
    return [
        Extension(
            "gdls_ik._fast",
            [f"{native}/_fast.c"],
            depends=[f"{native}/gdls_core.h", f"{native}/mcap_messages.h", f"{native}/cycle_limits.h", f"{native}/cdr_inputs.h"],
            include_dirs=[numpy.get_include()],
            # no fused multiply-add: native/cycle_limits.h reproduces math.hypot bit for bit (GCC and clang)
            extra_compile_args=["-ffp-contract=off"],
            define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION"), ("NPY_TARGET_VERSION", "NPY_1_22_API_VERSION")],
            optional=True,  # a failed compile is a warning, not a failed install
        )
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
    package_data={PACKAGE: ["py.typed", "schema/parameters.yaml", "_fast.pyi"]},
    ext_modules=native_extensions(),
    # What the core imports (test/test_dependencies.py compares this with the imports); rclpy and the ROS
    # message packages come from the ROS install (package.xml), not from pip.
    install_requires=[
        "setuptools",
        "numpy",
        "scipy",
        "pyyaml",
        "pin",
        "pygad",
        "mcap",
        "mcap-ros2-support",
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
