"""rosbag2's bag metadata (version 9, as ROS 2 Jazzy writes it) and the bag folder layout.

A rosbag2 bag is a folder: ``NAME/metadata.yaml`` plus the storage files it lists
(``NAME/NAME_0.mcap``).  ``ros2 bag info|play NAME`` and ``rosbags`` start from
``metadata.yaml``; the same metadata (without the ``rosbag2_bagfile_information`` key) is
also stored inside each MCAP file as the ``serialized_metadata`` entry of its ``rosbag2``
metadata record, so a bare ``.mcap`` carries it too.  Field names, nesting and units
(nanoseconds) follow ``rosbag2_storage/yaml.hpp`` of the Jazzy branch.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

VERSION = 9
STORAGE_IDENTIFIER = "mcap"
ROS_DISTRO = "jazzy"
METADATA_FILE = "metadata.yaml"
TOP_KEY = "rosbag2_bagfile_information"
#: Name of the MCAP metadata record and its entry (rosbag2_storage_mcap ``update_metadata``).
RECORD_NAME, RECORD_KEY = "rosbag2", "serialized_metadata"


class MetadataError(ValueError):
    """``metadata.yaml`` is missing, unreadable or not rosbag2's; ``str()`` says why."""


@dataclass
class TopicStats:
    """What the metadata says about one topic (the writer fills it as it goes)."""

    name: str
    type: str
    offered_qos_profiles: list[dict]
    type_description_hash: str
    message_count: int = 0


@dataclass
class FileStats:
    path: str  # relative to the bag folder
    starting_time: int = 0  # ns since the epoch, of the earliest message
    duration: int = 0  # ns, earliest to latest message
    message_count: int = 0
    topics: dict[str, TopicStats] = field(default_factory=dict)


def bag_metadata(file: FileStats, custom_data: dict[str, str] | None = None) -> dict[str, Any]:
    """The ``BagMetadata`` mapping of a one-file bag (``rosbag2_storage::BagMetadata``)."""
    return {
        "version": VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": int(file.duration)},
        "starting_time": {"nanoseconds_since_epoch": int(file.starting_time)},
        "message_count": int(file.message_count),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.offered_qos_profiles,
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": int(t.message_count),
            }
            for t in file.topics.values()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file.path],
        "files": [
            {
                "path": file.path,
                "starting_time": {"nanoseconds_since_epoch": int(file.starting_time)},
                "duration": {"nanoseconds": int(file.duration)},
                "message_count": int(file.message_count),
            }
        ],
        "custom_data": {str(k): str(v) for k, v in (custom_data or {}).items()} or None,
        "ros_distro": ROS_DISTRO,
    }


def dump(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, allow_unicode=False, width=1000)


def serialized_metadata(metadata: dict[str, Any]) -> str:
    """The ``serialized_metadata`` text stored in the MCAP ``rosbag2`` record."""
    return dump(metadata)


def metadata_yaml(metadata: dict[str, Any]) -> str:
    """The text of ``metadata.yaml``."""
    return dump({TOP_KEY: metadata})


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
