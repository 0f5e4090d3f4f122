"""Argument types shared by the ``handwrite`` subcommands (argparse ``type=`` callables).

Each turns one command-line word into a checked value or raises
:class:`argparse.ArgumentTypeError` with a message that names what was expected, which the
command line turns into one ``handwrite: error: ...`` line with exit status 2.
"""

from __future__ import annotations

import argparse
import math

__all__ = ["positive_int", "positive_float", "nonneg_float", "fraction", "seed"]


def _number(text: str, kind: type, what: str):
    try:
        v = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if kind is float and not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return v


def positive_int(text: str) -> int:
    """An integer > 0."""
    v = _number(text, int, "a positive integer")
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0."""
    v = _number(text, float, "a positive number")
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def nonneg_float(text: str) -> float:
    """A finite number >= 0."""
    v = _number(text, float, "a number >= 0")
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def fraction(text: str) -> float:
    """A number in [0, 1)."""
    v = nonneg_float(text)
    if v >= 1:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1), got {text!r}")
    return v


def seed(text: str) -> int:
    """A random seed: an integer in [0, 2^32) (NumPy's and torch's common range)."""
    v = _number(text, int, "an integer seed >= 0")
    if v < 0 or v >= 2**32:
        raise argparse.ArgumentTypeError(f"expected an integer seed in [0, 2^32), got {text!r}")
    return v
