"""handwrite: a simulated robot arm writes the digit it sees.

Heavy modules (OpenCV, PyTorch, Drake) load lazily: ``import handwriting`` is cheap, and
``handwriting.preprocess`` imports :mod:`handwriting.images` on first use.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

# public name -> module that defines it (loaded on first access)
_LAZY: dict[str, str] = {
    "preprocess": "handwriting.images",
    "PreprocessSettings": "handwriting.images",
    "read_image": "handwriting.images",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'handwriting' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
