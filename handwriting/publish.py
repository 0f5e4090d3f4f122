"""Publishing a run's output set as a whole, on any filesystem (:class:`OutputSet`).

A run writes its files into a temporary folder *inside* the output folder (so the final
renames never cross a filesystem: a mount point, a symlink to another disk and a writable
output folder in a read-only parent all work), then :meth:`OutputSet.publish` swaps them in:

1. take the output folder's lock (``fcntl.flock`` on the folder itself, or on the lock file
   ``.handwrite.lock`` where a folder cannot be locked), so two runs into one folder publish one
   after the other;
2. remove ``report.json`` first: from here on the folder says "no complete set";
3. remove the members of an earlier set that this set does not have (``recording.html`` after a
   ``--no-record`` rerun), and move this set's members (files and folders such as
   ``joints_bag/``) into place;
4. move ``report.json`` in last: its presence marks a complete set.

SIGINT and SIGTERM are held back while steps 2-4 run (they take milliseconds) and delivered
right after, so an interrupted run leaves either the old set or the new one, never a mix.
After SIGKILL (or a power cut) the folder may lack ``report.json``; the next run into it removes
the leftovers. Each temporary folder ``.handwrite-tmp-*`` is locked by its run for as long as it
lives; one that nobody holds belongs to a dead run and is removed by the next run, as are the
``.<out>.tmp-*`` folders that earlier versions made beside the output folder.

Only names this program writes are ever removed from the output folder (``known`` members and
the hidden temporary folders), never a user's other files.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import signal
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from handwriting.errors import DISK_FULL_ERRNOS, DiskFullError, OutputError

__all__ = ["OutputSet", "MARKER", "TMP_PREFIX", "LOCK_NAME", "output_error", "remove_stale"]

MARKER = "report.json"  # written last: a folder holding it holds a complete set
TMP_PREFIX = ".handwrite-tmp-"
LOCK_NAME = ".handwrite.lock"


def output_error(exc: OSError, what: str) -> OutputError:
    """The typed error for an OSError while writing ``what``: a full disk or quota is
    :class:`DiskFullError` (exit 3, valid but cannot be carried out), anything else
    :class:`OutputError` (exit 2)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.errno in DISK_FULL_ERRNOS:
        return DiskFullError(f"cannot write {what}: {reason} (free some space and run again)")
    return OutputError(f"cannot write {what}: {reason}")


def _lock_fd(path: Path, *, blocking: bool) -> int | None:
    """An fd of ``path`` (a folder) holding an exclusive flock, or None when ``blocking`` is
    False and someone else holds it."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
    except BlockingIOError:
        os.close(fd)
        return None
    except OSError:
        os.close(fd)
        raise
    return fd


@contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """Hold the output folder's publish lock (the folder itself; a lock file where folders
    cannot be flocked, e.g. some network filesystems)."""
    try:
        got = _lock_fd(folder, blocking=True)
    except OSError:
        got = None
    if got is None:
        got = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(got, fcntl.LOCK_EX)
    fd: int = got
    try:
        yield
    finally:
        os.close(fd)  # closing releases the flock


@contextmanager
def _signals_held() -> Iterator[None]:
    """Hold back SIGINT and SIGTERM (delivered when the block ends)."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def remove_stale(folder: Path, own: Path | None = None) -> list[Path]:
    """Remove the temporary folders of dead runs in ``folder`` (those no live run holds locked)
    and the ``.<name>.tmp-*`` folders earlier versions left beside it; returns what was removed."""
    removed = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        entries = []
    for p in entries:
        if not p.name.startswith(TMP_PREFIX) or p == own or not p.is_dir() or p.is_symlink():
            continue
        try:
            fd = _lock_fd(p, blocking=False)
        except OSError:
            continue
        if fd is None:
            continue  # a live run's
        try:
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
        finally:
            os.close(fd)
    parent = folder.parent
    try:
        siblings = list(parent.glob(f".{folder.name}.tmp-*"))
    except OSError:
        siblings = []
    for p in siblings:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def _missing_parents(folder: Path) -> list[Path]:
    """The folders that creating ``folder`` would create, deepest first."""
    out = []
    p = folder
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


class OutputSet:
    """The output folder of one run and its temporary folder (use as a context manager).

    ``with OutputSet(out_dir, known) as s:`` (or :meth:`open` ... :meth:`close`) creates the output folder (and its parents; the
    path is normalised first, so ``a/../b`` creates ``b`` only), removes dead runs' temporary
    folders and makes ``s.tmp``, a fresh locked folder inside it. Write the files there, then
    call :meth:`publish`. On leaving, the temporary folder is removed; if nothing was published,
    the folders this run created are removed too (none is left empty by a failed run).

    Parameters
    ----------
    out_dir : Path
        The output folder.
    known : iterable of str
        Every name a run may put in the output folder (files or folders): the members of an
        earlier set that may be removed.
    """

    def __init__(self, out_dir: Path, known: Iterable[str]):
        self.out_dir = Path(out_dir)
        self.folder = Path(os.path.realpath(self.out_dir))
        self.known = tuple(known)
        self.tmp: Path = Path()
        self.published: list[Path] = []
        self._created: list[Path] = []
        self._tmp_fd: int | None = None

    def open(self) -> OutputSet:
        """Create the output folder and the temporary folder (see the class notes)."""
        self._created = _missing_parents(self.folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            # under the folder's lock, so that no other run takes the fresh, not yet locked,
            # temporary folder for a dead run's
            with _folder_lock(self.folder):
                remove_stale(self.folder)
                self.tmp = Path(tempfile.mkdtemp(prefix=TMP_PREFIX, dir=self.folder))
                self._tmp_fd = _lock_fd(self.tmp, blocking=True)
        except OSError as exc:
            self._cleanup(ok=False)
            raise output_error(exc, f"the output folder {str(self.out_dir)!r}") from None
        return self

    def close(self) -> None:
        """Remove the temporary folder; and, if nothing was published, the folders
        :meth:`open` created."""
        self._cleanup(ok=bool(self.published))

    def __enter__(self) -> OutputSet:
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def _cleanup(self, ok: bool) -> None:
        if self._tmp_fd is not None:
            os.close(self._tmp_fd)
            self._tmp_fd = None
        if self.tmp != Path() and self.tmp.exists():
            shutil.rmtree(self.tmp, ignore_errors=True)
        if not ok:
            for p in self._created:  # deepest first; only if still empty
                try:
                    p.rmdir()
                except OSError:
                    break

    def publish(self) -> list[Path]:
        """Swap the temporary folder's members into the output folder as one set (see the
        module notes); returns their paths as named by ``out_dir``, in the order of ``known``
        (names not in it last)."""
        names = sorted(p.name for p in self.tmp.iterdir())
        if MARKER not in names:
            raise ValueError(f"the set has no {MARKER} (the marker of a complete set)")
        members = [n for n in names if n != MARKER] + [MARKER]
        try:
            with _folder_lock(self.folder), _signals_held():
                marker = self.folder / MARKER
                if marker.exists():
                    marker.unlink()
                for name in set(self.known) - set(names):
                    _remove(self.folder / name)
                for name in members:
                    src, dest = self.tmp / name, self.folder / name
                    if dest.is_dir() and not dest.is_symlink():
                        # a rename cannot replace a folder: move the old one aside (removed with tmp)
                        os.replace(dest, self.tmp / f".old-{name}")
                    elif src.is_dir() and (dest.exists() or dest.is_symlink()):
                        dest.unlink()  # a folder cannot replace a file in one rename either
                    os.replace(src, dest)
                _fsync_dir(self.folder)
        except OSError as exc:
            raise output_error(exc, f"the output files to {str(self.out_dir)!r}") from exc
        rank = {n: i for i, n in enumerate(self.known)}
        self.published = [self.out_dir / n for n in sorted(names, key=lambda n: (rank.get(n, len(rank)), n))]
        return self.published


def _fsync_dir(folder: Path) -> None:
    """Flush the folder's entries to disk where the filesystem allows it."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
