"""Fuzz every entry point of the compiled modules (gdls_ik.native._kernel, and _exit_after's Watchdog): `make
sanitize` runs it against a build with AddressSanitizer + UBSan, where any memory error or undefined behaviour
aborts the process (non-zero exit).

Inputs: random shapes (right, wrong, empty, 0-d, huge n), dtypes (float32, int, bool, complex, object, str),
layouts (Fortran order, negative and zero strides, misaligned views from ``np.frombuffer`` at odd offsets, read-only
buffers), values (NaN, ±inf, 1e308, subnormals, -0.0), parameters of every sign and size, the same buffer passed
as two arguments, and several threads at once on shared arrays while another thread rewrites them. A refusal is a
``ValueError`` or ``TypeError``; any other exception is a finding, as is a result of the wrong shape or a
non-finite result for finite accepted input.

    python test/fuzz_kernel.py                       # the kernel of this checkout
    python test/fuzz_kernel.py --kernel build/sanitize/lib --seconds 60
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import math
import sys
import threading
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

LAWS = range(-1, 7)  # 0..5 are laws; -1 and 6 must be refused
SCOPES = range(-1, 4)


def load(folder: str | None, name: str = "_kernel") -> ModuleType:
    if folder is None:
        return importlib.import_module(f"gdls_ik.native.{name}")
    found = sorted(Path(folder).rglob(f"{name}*.so"))
    if not found:
        raise SystemExit(f"no {name}*.so under {folder}")
    spec = importlib.util.spec_from_file_location(name, found[0])
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    print(f"fuzzing {found[0]}")
    return module


class Fuzz:
    def __init__(self, kernel: ModuleType, seed: int) -> None:
        self.k = kernel
        self.rng = np.random.default_rng(seed)
        self.findings: list[str] = []
        self.calls = 0
        self.refused = 0

    # -- inputs -------------------------------------------------------------------------------------------
    def values(self, shape: tuple[int, ...]) -> np.ndarray:
        rng = self.rng
        kind = rng.integers(6)
        if kind == 0:
            a = rng.normal(size=shape)
        elif kind == 1:
            a = rng.normal(size=shape) * 10.0 ** rng.uniform(-300, 300)
        elif kind == 2:
            a = np.zeros(shape)
        else:
            a = rng.normal(size=shape)
            special = np.array([np.nan, np.inf, -np.inf, 1e308, -1e308, 5e-324, -0.0, 1e30, 1e-30])
            mask = rng.random(shape) < 0.05 * kind
            a[mask] = rng.choice(special, size=int(mask.sum()))
        return a

    def layout(self, a: np.ndarray) -> Any:
        rng = self.rng
        choice = rng.integers(12)
        if choice == 0:
            return np.asfortranarray(a)
        if choice == 1 and a.ndim:
            return np.flip(a, axis=-1).copy()[..., ::-1]  # negative strides
        if choice == 2:
            raw = np.concatenate([np.zeros(int(rng.integers(1, 8)), np.uint8), np.ascontiguousarray(a).view(np.uint8).ravel()])
            offset = len(raw) - a.nbytes
            return np.frombuffer(raw.tobytes(), np.float64, a.size, offset).reshape(a.shape)  # misaligned, read-only
        if choice == 3:
            return a.astype(np.float32)
        if choice == 4:
            return a.astype(np.int64, casting="unsafe") if np.all(np.isfinite(a)) else a
        if choice == 5:
            return a.astype(complex)
        if choice == 6:
            return a.astype(object)
        if choice == 7:
            return a.tolist()
        if choice == 8 and a.ndim:
            big = np.repeat(a, 3, axis=-1)
            return big[..., ::3]  # strided view
        if choice == 9 and a.ndim and a.shape[0]:
            return np.broadcast_to(a[:1], a.shape)  # zero stride
        if choice == 10:
            return a.astype(bool)
        if choice == 11:
            return "not an array" if rng.random() < 0.5 else None
        return a

    def shape(self, right: tuple[int, ...]) -> tuple[int, ...]:
        rng = self.rng
        if rng.random() < 0.7:
            return right
        options = [(), (0,), (6,), (6, 0), (5, 7), (7, 6), (0, 6, 3), (2, 6, 0), (2, 5, 3), (6, 6, 6, 6), (6, 200)]
        return options[int(rng.integers(len(options)))]

    # -- calls ---------------------------------------------------------------------------------------------
    def call(
        self, name: str, function: Any, *args: Any, expect: tuple[tuple[int, ...], ...] | None = None, finite: bool = False
    ) -> None:
        self.calls += 1
        try:
            out = function(*args)
        except (ValueError, TypeError):
            self.refused += 1
            return
        except Exception as error:  # noqa: BLE001 - every other exception is a finding
            self.findings.append(f"{name}: {type(error).__name__}: {error}")
            return
        if expect is not None:
            arrays = out if isinstance(out, tuple) else (out,)
            shapes = tuple(np.shape(a) for a in arrays)
            if shapes != expect:
                self.findings.append(f"{name}: shapes {shapes}, expected {expect}")
            if finite and not all(np.all(np.isfinite(a)) for a in arrays):
                self.findings.append(f"{name}: a non-finite result for finite input")

    def one(self) -> None:
        rng, k = self.rng, self.k
        n = int(rng.integers(1, 10))
        count = int(rng.integers(0, 5))
        law, scope = int(rng.choice(list(LAWS))), int(rng.choice(list(SCOPES)))
        lam, eps, w0 = (float(v) for v in rng.choice([0.0, 0.09, 1e-300, 1e300, -1.0, np.nan, np.inf], 3))
        rcond = float(rng.choice([0.0, 1e-6, 1.0, -1.0, np.nan]))
        jac = self.values(self.shape((6, n)))
        xdot = self.values(self.shape((6,)))
        clean = jac.shape == (6, n) and xdot.shape == (6,) and np.all(np.isfinite(jac)) and np.all(np.isfinite(xdot))
        clean = clean and float(np.sum(jac * jac) + np.sum(xdot * xdot)) <= 1e60 and 0 <= law <= 5 and 0 <= scope <= 2
        clean = clean and all(np.isfinite(v) and v > 0 for v in (lam, eps, w0)) and 0 <= rcond <= 1
        self.call("solve", k.solve, self.layout(jac), self.layout(xdot), law, lam, eps, w0, rcond, scope)
        if clean:  # the plain layout: the answer has the stated shapes and is finite
            expect = ((n,), (6,), (6,), (6,))
            self.call("solve(clean)", k.solve, jac, xdot, law, lam, eps, w0, rcond, scope, expect=expect, finite=True)
        if rng.random() < 0.2 and jac.shape == (6, 6):  # xdot a view of the Jacobian's own buffer
            self.call("solve(aliased)", k.solve, jac, jac[0], law, lam, eps, w0, rcond, scope)
        jb = self.values(self.shape((count, 6, n)))
        xb = self.values(self.shape((count, 6)))
        per_row = [self.layout(self.values(self.shape((count,)))) if rng.random() < 0.5 else 0.1 for _ in range(3)]
        self.call("solve_batch", k.solve_batch, self.layout(jb), self.layout(xb), law, *per_row, rcond, scope)
        self.call("decomposition", k.decomposition, self.layout(jb if rng.random() < 0.5 else jac))
        sigma = self.values(self.shape((count, n)))
        self.call("damping", k.damping, self.layout(sigma), law, *per_row, scope)
        # kinematics: a chain of random placements (some refused), then q's of every kind
        dof = int(rng.integers(1, 9))
        placements = self.values(self.shape((dof, 4, 4)))
        tool = self.values(self.shape((4, 4)))
        revolute = rng.random(dof) < 0.7 if rng.random() < 0.9 else rng.random(dof + 1) < 0.5
        try:
            chain = k.Chain(self.layout(placements), self.layout(tool), revolute)
        except (ValueError, TypeError):
            self.refused += 1
            return
        except Exception as error:  # noqa: BLE001
            self.findings.append(f"Chain: {type(error).__name__}: {error}")
            return
        q = self.values(self.shape((dof,) if rng.random() < 0.5 else (count, dof)))
        self.call("forward_and_jacobian", chain.forward_and_jacobian, self.layout(q))
        joint = int(rng.integers(-2, dof + 2))
        self.call("frame", chain.frame, self.layout(q), joint, self.layout(self.values(self.shape((4, 4)))))


def threaded(kernel: ModuleType, seconds: float) -> list[str]:
    """Four threads solving on shared arrays while a fifth rewrites them (values, not shapes)."""
    rng = np.random.default_rng(1)
    jac = rng.normal(size=(256, 6, 7))
    xdot = rng.normal(size=(256, 6))
    chain = kernel.Chain(np.tile(np.eye(4), (7, 1, 1)), np.eye(4), np.ones(7, bool))
    q = rng.normal(size=(256, 7))
    stop = time.monotonic() + seconds
    findings: list[str] = []

    def work() -> None:
        try:
            while time.monotonic() < stop:
                kernel.solve_batch(jac, xdot, 4, np.full(256, 0.09), 0.037, 0.034, 1e-6, 0)
                kernel.decomposition(jac)
                chain.forward_and_jacobian(q)
                with contextlib.suppress(ValueError):
                    kernel.solve(jac[0], xdot[0], 4, 0.09, 0.037, 0.034, 1e-6, 0)
        except ValueError:  # a row rewritten to NaN between the checks and the loop is refused, not a finding
            pass
        except Exception as error:  # noqa: BLE001
            findings.append(f"thread: {type(error).__name__}: {error}")

    def scribble() -> None:
        while time.monotonic() < stop:
            jac[rng.integers(256)] = rng.normal(size=(6, 7)) * 10.0 ** rng.uniform(-10, 10)
            q[rng.integers(256)] = rng.normal(size=7)

    threads = [threading.Thread(target=work) for _ in range(4)] + [threading.Thread(target=scribble)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return findings


def watchdogs(module: ModuleType, count: int, seed: int) -> tuple[int, list[str]]:
    """Watchdog(seconds, code, message) with every kind of delay, code and message: a delay outside [0, 1e6]
    (NaN, ±inf, 1e300, -0.0 is in) and a wrong type are refused; one taken is at least 1000 s here and cancelled
    at once (its thread sleeps on, detached, and ends with the process)."""
    rng = np.random.default_rng(seed)
    delays = [math.nan, math.inf, -math.inf, 1e300, -1e300, -1.0, -5e-324, -0.0, 1e6 + 1.0, 9.3e9, 1.8e19, 1e6, 1e3, 5e5]
    codes: list[Any] = [0, 7, -1, 2**31 - 1, -(2**31), 2**31, 2**63, 1.5, "7", None]
    messages: list[Any] = ["", "stopped\n", "x" * 100_000, "\x00\ud7ff", b"bytes", None, 3]
    findings: list[str] = []
    refused = 0
    for _ in range(count):
        seconds: Any = delays[rng.integers(len(delays))] if rng.random() < 0.7 else float(10.0 ** rng.uniform(-3, 12))
        if rng.random() < 0.05:
            seconds = str(seconds)
        code, message = codes[rng.integers(len(codes))], messages[rng.integers(len(messages))]
        valid = isinstance(seconds, float) and 0.0 <= seconds <= 1e6
        if valid and seconds < 1e3:  # would end this process: not fuzzed here (test/test_exit_watchdog.py)
            continue
        try:
            module.Watchdog(seconds, code, message).cancel()
        except (ValueError, TypeError):
            refused += 1
            if valid and isinstance(code, int) and -(2**31) <= code < 2**31 and isinstance(message, str):
                findings.append(f"Watchdog({seconds!r}, {code!r}, …) refused a valid call")
        except Exception as error:  # noqa: BLE001
            findings.append(f"Watchdog({seconds!r}, {code!r}, …): {type(error).__name__}: {error}")
        else:
            if not valid:
                findings.append(f"Watchdog({seconds!r}, …) taken")
    return refused, findings


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kernel", help="a folder holding a build of _kernel*.so (default: the installed one)")
    parser.add_argument("--seconds", type=float, default=30.0, help="time for the single-thread fuzz (default 30)")
    parser.add_argument("--threads-seconds", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args(argv)
    kernel = load(args.kernel)
    start = time.monotonic()
    fuzz = Fuzz(kernel, args.seed)
    import warnings

    warnings.simplefilter("ignore")  # complex → float casts warn; the cast itself is what is fuzzed
    while time.monotonic() - start < args.seconds:
        fuzz.one()
    findings = fuzz.findings + threaded(kernel, args.threads_seconds)
    refused, watchdog_findings = watchdogs(load(args.kernel, "_exit_after"), 3000, args.seed)
    findings += watchdog_findings
    elapsed = time.monotonic() - start
    print(
        f"{fuzz.calls} calls ({fuzz.refused} refused) + threads + 3000 watchdogs ({refused} refused), "
        f"{elapsed:.1f} s: {len(findings)} findings"
    )
    for line in sorted(set(findings))[:30]:
        print("  " + line)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
