"""One owner per state file: an advisory lock beside it, naming the process that holds it.

Two nodes configured with the same ``state_file`` would append to one journal and replace
each other's snapshots: the journal is corrupted and a restart loses both beliefs.  So the
owner takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``PATH.lock`` (created mode 0644 beside
the state file) and writes its pid into it; a second owner (another process, or another
node in the same process: ``flock`` locks belong to the open file, not the process) is
refused with one line naming the holder's pid.  The kernel releases the lock when its
holder exits, kill -9 included, so a stale lock file (a pid that is gone) never blocks a
restart.  The lock file is never deleted: deleting it would let a third owner lock a new
file while the second still holds the old one.

Advisory: it keeps wbt_ros processes apart, not a ``cp`` or an editor.  In a directory the
process cannot write, the lock file may not exist and cannot be created: the state is then
opened read-only (:class:`~.store.DurableState` writes nothing there either), unlocked.
"""

from __future__ import annotations

import errno
import fcntl
import os
import stat
from pathlib import Path

#: Bytes read from a lock file for the holder's pid (a pid is at most 7 digits on Linux).
_PID_BYTES = 32


class StateFileLocked(OSError):
    """Another owner holds the state file's lock (one line naming its pid and the lock file),
    or ``PATH.lock`` is not a lock file (a link, a FIFO, a directory): the state file is refused."""


def lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")


class StateLock:
    """The lock of ``path`` (the snapshot's path), held from :meth:`acquire` to :meth:`release`."""

    def __init__(self, path: Path) -> None:
        self.state_path, self.path = path, lock_path(path)
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> bool:
        """Take the lock (a no-op when held).  True: locked; False: the directory is not
        writable and holds no lock file, so nothing was locked (read-only).  Raises
        :class:`StateFileLocked` when another owner holds it, OSError for anything else."""
        if self._fd is not None:
            return True
        flags = os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK  # never follows a link nor waits on a FIFO
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | flags, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise StateFileLocked(f"{self.path}: a symbolic link, not a lock file; refused") from None
            if exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS):
                raise
            try:  # read-only directory: an existing lock file still keeps out a writer elsewhere
                fd = os.open(self.path, os.O_RDONLY | flags)
            except FileNotFoundError:
                return False
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise StateFileLocked(f"{self.path}: not a regular file, not a lock file; refused")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_pid(fd)
            os.close(fd)
            raise StateFileLocked(
                f"{self.state_path} is in use by process {holder} (lock {self.path}); one node per state_file: refused"
            ) from None
        except OSError:
            os.close(fd)
            raise
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except OSError:
            pass  # read-only lock file: locked all the same, the pid just is not shown
        self._fd = fd
        return True

    def reacquire_if_replaced(self) -> None:
        """Before writing: if the lock file was removed (its directory removed and re-created)
        or never made (a read-only directory), take the lock on the file there now.
        StateFileLocked if another owner took it meanwhile."""
        if self._fd is not None:
            try:
                if os.path.samestat(os.stat(self.path), os.fstat(self._fd)):
                    return
            except FileNotFoundError:
                pass
        self.release()
        self.acquire()

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the last descriptor of the open file releases the flock
            self._fd = None


def _read_pid(fd: int) -> str:
    """The holder's pid as written in the lock file ('unknown' if it is not a number)."""
    try:
        text = os.pread(fd, _PID_BYTES, 0).decode("ascii", "replace").strip()
    except OSError:
        return "unknown"
    return text if text.isdigit() else "unknown"
