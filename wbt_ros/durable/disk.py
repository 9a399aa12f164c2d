"""The few file operations the durable store makes, each whole or not at all: positional and
sequential writes that finish, an atomic replace (temporary file, fsync, rename, fsync of the
directory), renaming a file aside without overwriting, and a bounded read that never blocks."""

from __future__ import annotations

import os
from pathlib import Path

from ..files import FileRefused, read_regular_file
from .records import JournalCorrupt


def pwrite_all(fd: int, data: bytes | bytearray, offset: int) -> None:
    view = memoryview(data)
    while view:
        n = os.pwrite(fd, view, offset)
        view, offset = view[n:], offset + n


def write_all(fd: int, data: bytes | bytearray) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def replace_atomically(target: Path, data: bytes, fsync: bool) -> None:
    """Temporary file beside ``target``, fsync, rename onto it, fsync the directory
    (``fsync=False``: no fsyncs, for tests that do not test durability)."""
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        write_all(fd, data)
        if fsync:
            os.fsync(fd)
    finally:
        os.close(fd)
    try:
        os.replace(tmp, target)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    if fsync:
        dfd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def move_aside(path: Path, stamp: str) -> Path:
    """Rename ``path`` to ``<name>.bad-<stamp>[-n]``, never over an existing file."""
    target, n = path.with_name(f"{path.name}.bad-{stamp}"), 1
    while target.exists():
        target, n = path.with_name(f"{path.name}.bad-{stamp}-{n}"), n + 1
    os.rename(path, target)
    return target


def same_file(path: Path, fd: int) -> bool:
    """``path`` still names the file open as ``fd`` (not removed, nor replaced)."""
    try:
        return os.path.samestat(os.stat(path), os.fstat(fd))
    except FileNotFoundError:
        return False


def read_bounded(path: Path, cap: int) -> bytes:
    """The bytes of regular file ``path`` (never blocks on a FIFO), JournalCorrupt beyond ``cap``
    or when it cannot be read (:func:`wbt_ros.files.read_regular_file` does the reading)."""
    try:
        return read_regular_file(path, cap)
    except FileRefused as exc:
        raise JournalCorrupt(str(exc)) from None
    except OSError as exc:
        raise JournalCorrupt(f"{path}: cannot open ({exc.strerror or exc})") from None
