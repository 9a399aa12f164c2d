"""Reading a rosbag2 bag folder's ``metadata.yaml`` (the BagMetadata, version 9 as Jazzy writes it).

A rosbag2 bag is a folder: ``NAME/metadata.yaml`` plus the storage files it lists
(``NAME/NAME_0.mcap``).  ``ros2 bag info|play NAME``, ``rosbags`` and our reader start from
``metadata.yaml``; this module checks just enough of it to read the bag, with one-line errors.
Writing it is ``rosbags``' (:mod:`.bag_writer`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

STORAGE_IDENTIFIER = "mcap"
METADATA_FILE = "metadata.yaml"
TOP_KEY = "rosbag2_bagfile_information"


class MetadataError(ValueError):
    """``metadata.yaml`` is missing, unreadable or not rosbag2's; ``str()`` says why."""


def read_metadata(folder: str | os.PathLike) -> dict[str, Any]:
    """``metadata.yaml`` of ``folder``, checked enough to read the bag (MetadataError: one line)."""
    path = Path(folder) / METADATA_FILE
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MetadataError(
            f"no {METADATA_FILE}: not a rosbag2 bag folder (for a bare MCAP file, give the .mcap file itself)"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MetadataError(f"{METADATA_FILE}: cannot read ({exc})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise MetadataError(f"{METADATA_FILE}: not valid YAML{at}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get(TOP_KEY), dict):
        raise MetadataError(f"{METADATA_FILE}: no '{TOP_KEY}' mapping")
    meta = doc[TOP_KEY]
    for key in ("version", "storage_identifier", "relative_file_paths", "message_count", "topics_with_message_count"):
        if key not in meta:
            raise MetadataError(f"{METADATA_FILE}: '{TOP_KEY}' has no '{key}'")
    if meta["storage_identifier"] != STORAGE_IDENTIFIER:
        raise MetadataError(
            f"{METADATA_FILE}: storage {meta['storage_identifier']!r} is not supported "
            f"(only {STORAGE_IDENTIFIER!r}; convert with `ros2 bag convert`)"
        )
    if meta.get("compression_mode") not in (None, "", "none", "NONE"):
        raise MetadataError(f"{METADATA_FILE}: compressed bags ({meta.get('compression_mode')}) are not supported")
    files = meta["relative_file_paths"]
    if not isinstance(files, list) or not files or not all(isinstance(f, str) and f for f in files):
        raise MetadataError(f"{METADATA_FILE}: 'relative_file_paths' must be a non-empty list of file names")
    return meta
