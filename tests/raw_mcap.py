"""MCAP files written record by record with the mcap library's own ``Writer``, for the bag
defects our :class:`~wbt_ros.bags.mcap_io.BagWriter` never writes: foreign or unparseable
schemas, dangling schema and channel ids, one topic on channels of two types."""

from __future__ import annotations

from pathlib import Path

from mcap.writer import CompressionType, Writer

from wbt_ros.bags.message_types import schema_text

#: CDR of std_msgs/String "robot" and "yield", and of std_msgs/Int32 7
ROBOT = b"\x00\x01\x00\x00\x06\x00\x00\x00robot\x00"
YIELD = b"\x00\x01\x00\x00\x06\x00\x00\x00yield\x00"
INT32_7 = b"\x00\x01\x00\x00\x07\x00\x00\x00"


def write_raw_mcap(
    path: Path,
    schemas: dict[str, bytes | None],
    channels: list[tuple[str, str | int]],
    messages: list[tuple[int, bytes]],
    compression: str = "NONE",
    metadata: dict[str, dict[str, str]] | None = None,
) -> Path:
    """``schemas``: name -> ros2msg text (None: the definition we ship for that type);
    ``channels``: (topic, schema name, or a raw schema id that may dangle); ``messages``: (index
    into ``channels``, or a raw channel id >= 100 that dangles, CDR bytes), log times 1, 2, ...
    Data-section CRCs are on (rosbag2 and our writer leave them off)."""
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType[compression], enable_data_crcs=True)
        w.start(profile="ros2", library="test")
        schema_ids = {
            name: w.register_schema(name, "ros2msg", text if text is not None else schema_text(name).encode())
            for name, text in schemas.items()
        }
        channel_ids = [
            w.register_channel(topic, "cdr", schema if isinstance(schema, int) else schema_ids[schema])
            for topic, schema in channels
        ]
        for t, (channel, data) in enumerate(messages, 1):
            w.add_message(channel if channel >= 100 else channel_ids[channel], t, data, t)
        for name, record in (metadata or {}).items():
            w.add_metadata(name, record)
        w.finish()
    return path
