"""Files on disk: their identity (SHA-256), reading them within bounds, replacing them atomically.

Model metadata, bag goldens and the evaluation record name their input files by SHA-256, so a
result can be traced to the exact bytes it was made from.  Every output file (model files,
checkpoints, CSV/JSON results, figures) is written to a temporary file in the target's
directory, flushed to disk and renamed into place, so a reader (the node loading a model, a
crash-restart reading a checkpoint) never sees half a file; it is created with mode 0666 less
the process umask, as ``open()`` would (``tempfile.mkstemp`` would make every output 0600).
Every input file the node reads (model, parameter and checkpoint files) goes through
:func:`read_regular_file`: a FIFO, device or directory is refused *before* it is read (a FIFO
would block the node for good, ``/dev/zero`` would fill its memory), and so is a file larger
than the caller's bound.  Standard library only: the node's runtime path uses it.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_CHUNK = 1 << 20  # bytes read at a time: hashing a large CSV needs no more memory than this
#: What a path is when it is not a regular file (``stat.S_IFMT`` -> words for the reason).
_FILE_KINDS = {
    stat.S_IFDIR: "a directory",
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket",
}


class FileRefused(ValueError):
    """An input path is not a regular file or is larger than its bound; ``str()`` is one line."""


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of the file's bytes (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_CHUNK), b""):
            h.update(chunk)
    return h.hexdigest()


def not_regular(st: os.stat_result) -> str | None:
    """Words saying what a non-regular file is (``"a FIFO (named pipe)"``), None for a regular file."""
    if stat.S_ISREG(st.st_mode):
        return None
    return _FILE_KINDS.get(stat.S_IFMT(st.st_mode), "not a regular file")


def regular_file_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be an input file (it exists and is not a regular file), else None.

    ``os.stat`` never blocks, whatever the path is; a missing path is not a problem here."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    kind = not_regular(st)
    return f"{os.fspath(path)} is {kind}, not a regular file" if kind else None


def read_regular_file(path: str | os.PathLike, max_bytes: int) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; never blocks.

    Raises FileNotFoundError (so callers can tell "missing" from "bad"), another OSError when
    it cannot be opened, or :class:`FileRefused` (one line) when ``path`` is a FIFO, device,
    directory or socket, or is (or grows while being read) larger than ``max_bytes``.  The type
    is checked with ``stat`` before opening and with ``fstat`` on the descriptor after (the path
    may have been swapped in between); the open is non-blocking, so a FIFO swapped in cannot
    wait for a writer either.
    """
    name = os.fspath(path)
    problem = regular_file_problem(name)
    if problem:
        raise FileRefused(problem)
    fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        kind = not_regular(st)
        if kind:
            raise FileRefused(f"{name} is {kind}, not a regular file")
        if st.st_size > max_bytes:
            raise FileRefused(f"{name} is {st.st_size} bytes, more than the {max_bytes} allowed")
        chunks, size = [], 0
        while size <= max_bytes:
            chunk = os.read(fd, min(_CHUNK, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > max_bytes:
            raise FileRefused(f"{name} grew past the {max_bytes} bytes allowed while being read")
        return b"".join(chunks)
    finally:
        os.close(fd)


def _create_beside(path: Path, suffix: str, mode: int) -> Path:
    """A new, empty file ``.<name>.<random><suffix>`` in ``path``'s directory (``mode`` & ~umask)."""
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}{suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, mode)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"{path.parent}: no free temporary name for {path.name} after 100 tries")


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp", mode: int = 0o666) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that wants a file name (e.g. savefig).

    When the block ends normally the file is fsynced and renamed onto ``path``; on any
    exception it is removed and ``path`` is untouched.  Creates missing parent directories.
    The file gets ``mode`` (0666 by default; 0600 for rider data) less the umask (a replaced
    file's own mode is not kept).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _create_beside(path, suffix, mode)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: str | os.PathLike, content: str | bytes, mode: int = 0o666) -> None:
    """Write ``content`` (text as UTF-8, or bytes) so readers see the old file or the new one
    (``mode``: as :func:`atomic_path`'s)."""
    data = content.encode("utf-8") if isinstance(content, str) else content
    with atomic_path(path, mode=mode) as tmp:
        tmp.write_bytes(data)
