"""Locks of results folders and temporary folders: held by a live run, released by the kernel when it ends.

A folder's lock is ``flock`` on its sibling ``NAME.lock``: the clean-up of folders that interrupted
runs left (:func:`nanotune.io.results.sweep_stale`) removes only unlocked ones. Without ``flock``
(Windows) there is no lock and the age limit decides.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

try:  # POSIX; elsewhere temporary folders fall back to the age rule
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None


def lock_file(folder: Path) -> Path:
    """The lock file of a folder: its sibling ``NAME.lock``."""
    return Path(folder).parent / f"{Path(folder).name}.lock"


def _take_lock(folder: Path) -> int | None:
    """Hold the lock of ``folder`` (its sibling ``NAME.lock``); the file descriptor, or ``None`` without ``flock``."""
    if fcntl is None:
        return None
    fd = os.open(lock_file(folder), os.O_CREAT | os.O_RDWR, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, f"{os.getpid()}\n".encode())
    except OSError:
        os.close(fd)
        raise
    return fd


def _release_lock(folder: Path, fd: int | None) -> None:
    if fd is None:
        return
    with contextlib.suppress(OSError):
        lock_file(folder).unlink()
    with contextlib.suppress(OSError):
        os.close(fd)


def is_locked(folder: Path) -> bool | None:
    """Whether a live process holds ``folder``'s lock (``None``: it has no lock file, or ``flock`` is missing)."""
    lock = lock_file(folder)
    if fcntl is None or not lock.is_file():
        return None
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        return exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK)
    finally:
        os.close(fd)
    return False


@contextlib.contextmanager
def locked_temp_folder(parent: Path, prefix: str) -> Iterator[Path]:
    """A new temporary folder in ``parent`` held locked (:func:`sweep_stale` leaves it alone) for the block.

    The folder is not removed at the end: the caller moves it into place or removes it; its lock
    file is removed.

    Parameters
    ----------
    parent : pathlib.Path
        The folder to create it in.
    prefix : str
        The start of its name (``.NAME.tmp-``).

    Yields
    ------
    pathlib.Path
        The folder.
    """
    tmp = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    try:
        fd = _take_lock(tmp)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    try:
        yield tmp
    finally:
        _release_lock(tmp, fd)


__all__ = ["is_locked", "lock_file", "locked_temp_folder"]
