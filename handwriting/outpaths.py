"""The checks that an output file or folder can be written, before any long work (the commands'
``--out``, ``--preview``, ``--figure``, the training's model file; ``handwrite IMAGE``'s and
``handwrite batch``'s output folder).

Imports only the standard library and :mod:`handwriting.errors`.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from handwriting.errors import OutputError

__all__ = ["check_output_file", "check_output_folder"]


def check_output_file(path: str | os.PathLike, what: str = "output path", *, parent_must_exist: bool = False) -> Path:
    """Refuse an output file path that is a folder, or whose folder is not a folder, cannot be
    written or (with ``parent_must_exist``) does not exist. ``what`` names the path in the
    message (``"output path"``, ``"model path"``, ...). Returns the path; raises
    :class:`~handwriting.errors.OutputError` (exit 2)."""
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{what} {str(p)!r} is a folder, expected a file")
    parent = p.parent
    if parent_must_exist and not parent.is_dir():
        raise OutputError(f"cannot write {str(p)!r}: folder {str(parent)!r} does not exist")
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"cannot write {str(p)!r}: {str(parent)!r} is not a folder")
    if parent.exists() and not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write {str(p)!r}: folder {str(parent)!r} is not writable")
    return p


def check_output_folder(out: Path) -> None:
    """Refuse an output path that is a file, or a folder that cannot be created or written.

    Writability is tried, not inferred from permission bits (root ignores them; a read-only
    file system does not): a temporary file is made and removed in the nearest existing folder.
    """
    if out.exists() and not out.is_dir():
        raise OutputError(f"output path {str(out)!r} is a file, expected a folder")
    probe = out
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"cannot create output folder {str(out)!r}: {str(probe)!r} is not a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=".handwrite-probe-", dir=probe)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise OutputError(f"output folder {str(probe)!r} is not writable ({exc.strerror or exc})") from None
