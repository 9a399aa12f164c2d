"""The MCAP storage file of a bag: a storage plugin for ``rosbags``' rosbag2 writer, kept ours.

``rosbags.rosbag2.Writer`` does the rosbag2 part (the bag folder, ``metadata.yaml`` version 9,
connections, counts, the QoS YAML, schema texts and RIHS01 hashes from its type store) and
hands each record to a storage plugin.  Its own MCAP plugin cannot write what Jazzy's
rosbag2 writes, so this one does, with the ``mcap`` library's writer (the reader's library):

* chunk and summary CRCs (rosbags writes 0, "no CRC"; rosbag2's MCAP writer writes them, and
  our reader checks them);
* the ``topic_type_hash`` channel metadata beside ``offered_qos_profiles`` (rosbags writes
  only the QoS; rosbag2 and Foxglove read the hash from the channel);
* the publisher's time as ``publish_time`` and a sequence number (rosbags' ``write`` takes one
  timestamp and writes it twice); ``wbt record`` keeps the source time there as rosbag2 does;
* a file name of our choosing (``NAME_0.mcap`` as rosbag2 names it; rosbags writes
  ``NAME.mcap``) and a fixed ``library`` field (rosbags writes its version, which would make
  the committed bags change with every rosbags release);
* our own metadata records (``wbt_scenario``, ``wbt_recording``) beside the ``rosbag2`` one.

It implements the plugin interface ``rosbags.rosbag2.writer.StorageWriter`` (``add_msgtype``,
``add_connection``, ``write``, ``close``, ``abort``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
#: The MCAP metadata record rosbag2 stores the bag's metadata in (rosbag2_storage_mcap).
RECORD_NAME, RECORD_KEY = "rosbag2", "serialized_metadata"
#: The ROS distribution the bags are for (the 'ros' extra's rclpy wheels): what rosbag2 writes as
#: ``ros_distro``; rosbags' writer writes its own name there instead.
ROS_DISTRO = "jazzy"


def with_ros_distro(metadata_yaml: str) -> str:
    """rosbags' BagMetadata YAML with ``ros_distro: rosbags`` made the real distribution's."""
    return re.sub(r"^(\s*ros_distro:) rosbags$", rf"\1 {ROS_DISTRO}", metadata_yaml, flags=re.M)


class McapStorage:
    """One MCAP file, chunked and indexed, uncompressed (rosbag2's defaults), CRCs on."""

    def __init__(self, path: Path, library: str, chunk_size: int = 1024 * 1024):
        self.path = path
        self._file = open(path, "xb")  # noqa: SIM115 -- closed by close()/abort()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._writer.start(profile=PROFILE, library=library)
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}  # rosbags connection id -> MCAP channel id
        self._stamp: tuple[int | None, int] = (None, 0)

    def add_msgtype(self, connection: Any) -> None:
        self._schemas[connection.msgtype] = self._writer.register_schema(
            connection.msgtype, SCHEMA_ENCODING, connection.msgdef.data.encode()
        )

    def add_connection(self, connection: Any, offered_qos_profiles: str) -> None:
        self._channels[connection.id] = self._writer.register_channel(
            connection.topic,
            connection.ext.serialization_format,
            self._schemas[connection.msgtype],
            {"offered_qos_profiles": offered_qos_profiles, "topic_type_hash": connection.digest},
        )

    def next_message(self, publish_time: int | None, sequence: int) -> None:
        """The publish time and sequence of the message the next ``write`` stores."""
        self._stamp = (publish_time, sequence)

    def write(self, connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        publish_time, sequence = self._stamp
        self._stamp = (None, 0)
        self._writer.add_message(
            self._channels[connection.id],
            int(timestamp),
            bytes(data),
            int(timestamp if publish_time is None else publish_time),
            int(sequence),
        )

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def close(self, version: int, metadata: str) -> None:
        """Write the ``rosbag2`` record (``metadata``: the BagMetadata YAML), the summary; fsync."""
        self._writer.add_metadata(RECORD_NAME, {RECORD_KEY: with_ros_distro(metadata)})
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()

    def abort(self) -> None:
        self._file.close()
