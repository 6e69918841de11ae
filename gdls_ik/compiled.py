"""The optional compiled path (``gdls_ik._fast``, sources in ``native/``), for one configuration and for a batch.

``Resolver.solve`` and ``Robot.forward_and_jacobian`` try it first for one configuration, and take the numpy /
Pinocchio path (the reference it is tested against) when it is absent or hands the problem back (it returns
None for anything but a finite float64 single pair it solves: the numpy path then converts, validates and
raises). A batch passes the numpy path's checks first, then the C loop solves its rows with the GIL released
(``Solver.batch``, ``Chain.batch``); a row the C eigen-solver does not converge on is solved on numpy. The
compiled path is absent when the build had no C compiler or numpy headers, when its numpy ABI does not match,
or when the environment sets ``GDLS_IK_NATIVE=0`` (read once, at import): then everything runs on numpy.

``NATIVE`` says which path runs; ``REASON`` says why not, when it does not.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

#: The method codes of the C solver; a method missing here (sdls) always runs on numpy.
METHOD_CODES = {"pinv": 0, "dls": 1, "cdls": 2, "mdls": 3, "gdls": 4, "nakamura": 5}
SCOPE_CODES = {"smallest": 0, "singular": 1, "all": 2}
ENVIRONMENT = "GDLS_IK_NATIVE"
#: A compiled batch solve from this many rows on is split over two threads (gdls_ik.batching.map_halves): a row
#: costs ~2 µs, the hand-off to the pool ~40 µs. Its FK + J (~0.2 µs a row) splits from batching.MIN_SPLIT.
MIN_SPLIT_SOLVE = 1024


#: The interface this package expects of the extension (native/_fast.c's GDLS_FAST_API): a build of another one
#: (an older .so a failed rebuild left in place) is not used, as if it were not built.
API = 2


def _load() -> tuple[ModuleType | None, str]:
    if os.environ.get(ENVIRONMENT, "1").strip().lower() in ("0", "false", "no", "off"):
        return None, f"disabled by {ENVIRONMENT}={os.environ[ENVIRONMENT]}"
    try:
        _fast = importlib.import_module("gdls_ik._fast")  # by name: a submodule, not the package's __init__
    except ImportError as error:  # not built (no compiler at install time), or built against another numpy ABI
        return None, f"gdls_ik._fast is not importable ({error}); `make venv` or `make native` builds it"
    return usable(_fast)


def usable(module: ModuleType) -> tuple[ModuleType | None, str]:
    """``module`` if it is the extension this package expects (its ``API``), else None and why."""
    api = getattr(module, "API", None)
    if api != API:
        return None, f"gdls_ik._fast is a build of interface {api}, not {API} (stale); `make native` rebuilds it"
    return module, ""


fast, REASON = _load()
#: True when the compiled path is in use.
NATIVE = fast is not None
#: The most joints the C code takes (its stack buffers; the extension's own constant); wider runs on numpy.
MAX_JOINTS: int = fast.MAX_JOINTS if fast is not None else 0
