"""Timing shared by the bench scripts: each call of a function timed on its own, after warm-up.

    from bench.timing import times_ms
    ts = times_ms(lambda: work(x), repeat=100)   # list of ms, one per call
    statistics.median(ts), min(ts)

(The scripts put the repository root on ``sys.path`` first, so ``bench.timing`` imports
whether they run as ``python bench/NAME.py`` or from another folder.)
"""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import tarfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["baseline_package", "baseline_tree", "load_average", "times_ms"]

REPO = Path(__file__).resolve().parents[1]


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


def baseline_tree(rev: str, folder: Path) -> Path:
    """The tree at git revision ``rev`` (``git archive``) unpacked into ``folder`` (made), or
    ``rev`` itself if it is a folder holding that tree; for the benches' ``--baseline REV``."""
    if Path(rev).is_dir():
        return Path(rev).resolve()
    folder.mkdir(parents=True)
    _unpack(rev, folder)
    return folder


def _unpack(rev: str, folder: Path, *paths: str) -> None:
    """``git archive rev [paths]`` unpacked into the existing ``folder``."""
    data = subprocess.run(["git", "archive", rev, *paths], cwd=REPO, capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(folder, filter="data")


def baseline_package(rev: str, package: str, folder: Path) -> str:
    """``rev``'s ``package/`` (``git archive``) unpacked under ``folder`` as the package
    ``{package}_baseline``, its own imports of ``package`` renamed, and ``folder`` put first on
    ``sys.path``; returns the new name (import its modules from it; the rest is this tree's)."""
    _unpack(rev, folder, package)
    name = f"{package}_baseline"
    (folder / package).rename(folder / name)
    for f in (folder / name).glob("*.py"):
        f.write_text(re.sub(rf"\b{package}(?=[. ])", name, f.read_text()))
    sys.path.insert(0, str(folder))
    return name


def load_average() -> str:
    """The machine's 1, 5 and 15 minute load averages and its CPU count, for a bench's output."""
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} CPUs"
