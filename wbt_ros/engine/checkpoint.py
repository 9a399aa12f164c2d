"""Belief checkpoints on disk: atomic writes, strict reads, corrupt files moved aside.

A checkpoint is a small JSON document.  It names the model it belongs to (fingerprint), so
a belief is never restored into a different model.  Reads raise :class:`CheckpointError`
with one line; the caller decides to :func:`quarantine` the file (never overwritten).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from ..model.model_file import write_atomic

CHECKPOINT_SCHEMA = 1
CHECKPOINT_KIND = "wbt_ros/belief_checkpoint"


class CheckpointError(ValueError):
    """A checkpoint is unreadable, corrupt or belongs to another model."""


def write_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> None:
    doc = {"kind": CHECKPOINT_KIND, "schema_version": CHECKPOINT_SCHEMA, **state}
    write_atomic(Path(path), json.dumps(doc, separators=(",", ":")))


def read_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: unreadable checkpoint ({exc.__class__.__name__}: {exc})") from None
    if not isinstance(doc, dict) or doc.get("kind") != CHECKPOINT_KIND:
        raise CheckpointError(f"{path}: not a wbt_ros belief checkpoint")
    if doc.get("schema_version") != CHECKPOINT_SCHEMA:
        raise CheckpointError(f"{path}: checkpoint schema {doc.get('schema_version')!r}, expected {CHECKPOINT_SCHEMA}")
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
