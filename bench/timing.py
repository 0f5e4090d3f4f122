"""Timing shared by the bench scripts: each call of a function timed on its own, after warm-up.

    from bench.timing import times_ms
    ts = times_ms(lambda: work(x), repeat=100)   # list of ms, one per call
    statistics.median(ts), min(ts)

(The scripts put the repository root on ``sys.path`` first, so ``bench.timing`` imports
whether they run as ``python bench/NAME.py`` or from another folder.)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

__all__ = ["times_ms"]


def times_ms(fn: Callable[[], Any], repeat: int, *, warmup: int = 5) -> list[float]:
    """Wall time of each of ``repeat`` calls of ``fn`` (ms), after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out
