"""Belief checkpoints on disk: atomic writes, bounded strict reads, corrupt files moved aside.

A checkpoint is a small JSON document.  It names the model it belongs to (fingerprint), so
a belief is never restored into a different model.  Reads raise :class:`CheckpointError`
with one line; the caller decides to :func:`quarantine` the file (never overwritten).  The
read is bounded like every input file (``files.read_regular_file``: a regular file of at most
:data:`MAX_CHECKPOINT_BYTES`, never a FIFO or device); JSON that nests too deep for the parser
(``RecursionError``), ``NaN``/``Infinity`` (not JSON) and any other parser failure are one
CheckpointError.  What the parsed document must hold is ``wbt_ros.timeline.checkpoint_document``'s.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from ..files import FileRefused, read_regular_file, write_atomic

CHECKPOINT_SCHEMA = 1
CHECKPOINT_KIND = "wbt_ros/belief_checkpoint"
#: Largest checkpoint read (bytes).  The node's own stay far below: the belief, at most
#: ``max_other_agents`` wO vectors and the events of one reorder window (~300 bytes each).
MAX_CHECKPOINT_BYTES = 64 << 20


class CheckpointError(ValueError):
    """A checkpoint is unreadable, corrupt or belongs to another model."""


def write_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> None:
    doc = {"kind": CHECKPOINT_KIND, "schema_version": CHECKPOINT_SCHEMA, **state}
    write_atomic(Path(path), json.dumps(doc, separators=(",", ":")))


def _not_json(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def one_line(exc: BaseException, limit: int = 200) -> str:
    """``Type: message`` of an exception on one line of at most ``limit`` characters."""
    text = " ".join(str(exc).split())
    return f"{exc.__class__.__name__}: {text[:limit]}{'...' if len(text) > limit else ''}"


def parse_checkpoint(data: bytes, where: str) -> Any:
    """The JSON document in ``data``; CheckpointError (one line) for anything that is not JSON."""
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_not_json)
    except Exception as exc:  # noqa: BLE001 -- RecursionError, UnicodeDecodeError, ...: all are "unreadable"
        raise CheckpointError(f"{where}: unreadable checkpoint ({one_line(exc)})") from None


def read_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """The parsed checkpoint with its kind and schema checked (FileNotFoundError if there is none)."""
    path = Path(path)
    try:
        data = read_regular_file(path, MAX_CHECKPOINT_BYTES)
    except FileNotFoundError:
        raise
    except (OSError, FileRefused) as exc:
        raise CheckpointError(f"{path}: unreadable checkpoint ({one_line(exc)})") from None
    doc = parse_checkpoint(data, str(path))
    if not isinstance(doc, dict) or doc.get("kind") != CHECKPOINT_KIND:
        raise CheckpointError(f"{path}: not a wbt_ros belief checkpoint")
    if doc.get("schema_version") != CHECKPOINT_SCHEMA:
        raise CheckpointError(
            f"{path}: checkpoint schema {str(doc.get('schema_version'))[:20]!r}, expected {CHECKPOINT_SCHEMA}"
        )
    return doc


def quarantine(path: str | os.PathLike) -> Path:
    """Move a bad checkpoint aside to ``<name>.bad-<UTC time>[-n]``; never overwrite."""
    path = Path(path)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    target = path.with_name(f"{path.name}.bad-{stamp}")
    n = 1
    while target.exists():
        target = path.with_name(f"{path.name}.bad-{stamp}-{n}")
        n += 1
    os.rename(path, target)
    return target
