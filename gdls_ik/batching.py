"""Large batches split across two threads: numpy's linear algebra and ufuncs release the GIL."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

#: Below this many configurations the thread hand-off costs more than it saves.
MIN_SPLIT = 4096
_WORKERS = max(1, min(2, os.cpu_count() or 1))
_pool: ThreadPoolExecutor | None = None


def _forget_pool() -> None:
    """A forked child inherits the pool object but not its threads: start a fresh one when needed."""
    global _pool
    _pool = None


os.register_at_fork(after_in_child=_forget_pool)


def map_halves(function: Callable[..., T], *arrays: np.ndarray) -> list[T]:
    """``function`` on the whole batch, or on its two halves in parallel when the batch is large."""
    count = len(arrays[0])
    if count < MIN_SPLIT or _WORKERS < 2:
        return [function(*arrays)]
    global _pool
    if _pool is None:
        _pool = ThreadPoolExecutor(max_workers=_WORKERS, thread_name_prefix="gdls_ik_batch")
    half = count // 2
    # map() takes one iterable per argument: (first half, second half) of each array.
    return list(_pool.map(function, *((a[:half], a[half:]) for a in arrays)))


def concatenate(parts: list[Any]) -> Any:
    """Join the results of :func:`map_halves`: arrays, or tuples / dataclasses of arrays, along axis 0."""
    first = parts[0]
    if len(parts) == 1:
        return first
    if isinstance(first, np.ndarray):
        return np.concatenate(parts)
    if isinstance(first, tuple):
        return tuple(np.concatenate(items) for items in zip(*parts, strict=True))
    fields = first.__slots__
    return type(first)(*(np.concatenate([getattr(p, f) for p in parts]) for f in fields))
