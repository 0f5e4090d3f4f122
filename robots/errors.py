"""Typed exceptions of the ``robots`` package.

Every exception carries an ``exit_code`` class attribute that the command line maps to its
exit status (2: bad input, 3: valid request that cannot be carried out).
"""

from __future__ import annotations


class RobotError(Exception):
    """Base class of every error raised by :mod:`robots`."""

    exit_code = 3


class UnknownRobotError(RobotError, ValueError):
    """A robot name that is not in the registry. The message lists the valid names."""

    exit_code = 2

    def __init__(self, name: str, valid: list[str] | tuple[str, ...]):
        self.name = name
        self.valid = tuple(valid)
        super().__init__(f"unknown robot {name!r} (choose from {', '.join(self.valid)})")


class SimulationError(RobotError):
    """The simulation could not be carried out (diverged, non-finite state, ...)."""

    exit_code = 3
