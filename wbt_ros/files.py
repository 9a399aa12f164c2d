"""Files on disk: their identity (SHA-256) and replacing them atomically.

Model metadata, bag goldens and the evaluation record name their input files by SHA-256, so a
result can be traced to the exact bytes it was made from.  Every output file (model files,
checkpoints, CSV/JSON results, figures) is written to a temporary file in the target's
directory, flushed to disk and renamed into place, so a reader (the node loading a model, a
crash-restart reading a checkpoint) never sees half a file.  Standard library only: the node's
runtime path uses it.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_CHUNK = 1 << 20  # bytes read at a time: hashing a large CSV needs no more memory than this


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of the file's bytes (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_CHUNK), b""):
            h.update(chunk)
    return h.hexdigest()


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that wants a file name (e.g. savefig).

    When the block ends normally the file is fsynced and renamed onto ``path``; on any
    exception it is removed and ``path`` is untouched.  Creates missing parent directories.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: str | os.PathLike, content: str | bytes) -> None:
    """Write ``content`` (text as UTF-8, or bytes) so readers see the old file or the new one."""
    data = content.encode("utf-8") if isinstance(content, str) else content
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
