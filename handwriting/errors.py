"""Typed exceptions of the ``handwriting`` package.

Every exception carries an ``exit_code`` class attribute that the command line maps to its
exit status (2: bad input or usage, 3: valid request that cannot be carried out).
"""

from __future__ import annotations

import errno

#: The errnos of a full disk or quota: a valid request that cannot be carried out (exit 3).
DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)


class HandwriteError(Exception):
    """Base class of every error raised by :mod:`handwriting`."""

    exit_code = 2


class ImageError(HandwriteError, ValueError):
    """An input image that cannot be used: missing, unreadable, not an image, too large, blank."""


class ImageNotFoundError(ImageError, FileNotFoundError):
    """The image path does not exist or is not a regular file."""


class NotAnImageError(ImageError):
    """The file exists but is empty, truncated or not a decodable image."""


class ImageUnreadableError(ImageError, PermissionError):
    """The image file exists but cannot be opened for reading (permissions)."""


class ImageTooLargeError(ImageError):
    """The image is absurdly large (refused from its header, before decoding)."""


class BlankImageError(ImageError):
    """The image holds no ink: a blank page or a constant image, or too small to hold a digit."""


class NoDigitsError(ImageError):
    """Nothing digit-like was found in the image."""


class DatasetError(HandwriteError):
    """A dataset file is missing or malformed, or a dataset request is invalid."""


class ModelError(HandwriteError):
    """A model file is missing, malformed or incompatible."""


class OutputError(HandwriteError):
    """The output location cannot be used (a file where a folder is needed, not writable)."""


class DiskFullError(OutputError):
    """The output cannot be written because the disk (or the quota) is full: a valid request
    that cannot be carried out (exit status 3)."""

    exit_code = 3


class SettingError(HandwriteError):
    """A run setting outside the range the robot and its paper can carry out (``--height-mm``,
    ``--rate``): bad input, the message names the valid range."""


class NotADigitError(NoDigitsError):
    """The picture holds ink, but what it shows is not a digit (noise, shapes, a doodle, a
    letter); ``--force`` writes it anyway."""


def exit_status(exc: BaseException) -> tuple[int, str]:
    """The exit status and the one-line message of an exception that ended a command (or, in
    ``handwrite batch``, one item): a typed error's ``exit_code`` and text; 3 for running out
    of memory or disk space; 1 (an internal error) for anything else. The text is one line."""
    code = getattr(exc, "exit_code", None)
    if isinstance(code, int):
        text = str(exc)
    elif isinstance(exc, MemoryError):
        code, text = 3, "out of memory"
    elif isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS:
        where = f" ({exc.filename})" if exc.filename else ""
        code, text = 3, f"no space left on the disk{where}: free some space and run again"
    else:
        code, text = 1, f"internal error: {type(exc).__name__}: {exc}"
    return code, " ".join(text.split()) or type(exc).__name__
