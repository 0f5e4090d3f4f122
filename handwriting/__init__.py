"""handwrite: a robot arm writes the digit it sees (image -> CIMEDNet -> DMP -> pen path).

``import handwriting`` is cheap: :func:`load_model` (the network in NumPy, no torch:
:mod:`handwriting.inference`) and :func:`preprocess` (OpenCV) are imported on first use.

>>> import handwriting
>>> model = handwriting.load_model()                 # the shipped model
>>> x = handwriting.preprocess("digit.png")          # any image -> (40, 40) float32
>>> trajs = model.predict_trajectories(x[None])      # (1, 301, 2) pixel coordinates
>>> paths = handwriting.trace("digit.png")           # [(301, 2)] per digit, image pixels (refined)
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

# The package's logger stays silent unless the application configures logging (library convention).
logging.getLogger(__name__).addHandler(logging.NullHandler())

if TYPE_CHECKING:  # what editors and type checkers see; at run time __getattr__ imports on first use
    from handwriting.images import preprocess
    from handwriting.inference import load_model
    from handwriting.tracing import trace

__all__ = ["load_model", "preprocess", "trace"]

_LAZY = {"load_model": "handwriting.inference", "preprocess": "handwriting.images", "trace": "handwriting.tracing"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'handwriting' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
