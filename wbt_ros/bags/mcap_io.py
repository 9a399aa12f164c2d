"""Reading and writing ROS 2 bags in MCAP, the format rosbag2 writes by default.

The writer and the reader mirror each other: :class:`BagWriter` writes the ``ros2`` profile,
``cdr`` messages, ``ros2msg`` schemas (full rosbag2 dependency text, see :mod:`.ros2msg`) and
the ``offered_qos_profiles`` channel metadata rosbag2 expects; :func:`read_bag` reads any file
of that profile (ours, ``ros2 bag record -s mcap``, Foxglove) into plain dataclasses.

Errors are :class:`BagError`: one line naming the file, the record (index and byte offset)
and what is wrong.  Reading never needs a ROS graph or rclpy.  Writing goes to a temporary
file beside the target and is linked into place only when the file is complete, so a crash
never leaves a half-written bag under the requested name and an existing file is never
overwritten.
"""

from __future__ import annotations

import io
import os
import struct
import tempfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .ros2msg import UnknownMessageType, full_definition, offered_qos_profiles

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
LIBRARY = "wbt_ros.bags"
#: The ``rosbag2`` metadata record we write: ROS_DISTRO only, as rosbag2 up to Humble wrote it.
#: rosbag2's MCAP reader then takes the bag's metadata version as 8, i.e. reads the channels'
#: ``offered_qos_profiles`` with integer enums (what :func:`.ros2msg.offered_qos_profiles`
#: writes); without the record, Jazzy would assume its own version 9 (string enums).
ROSBAG2_METADATA = ("rosbag2", {"ROS_DISTRO": "jazzy"})


class BagError(Exception):
    """A bag that cannot be read or written; ``str()`` is one line: file, where, why."""

    def __init__(self, path: str | os.PathLike, where: str, reason: str):
        self.path, self.where, self.reason = str(path), where, reason
        super().__init__(f"{self.path}: {where}: {reason}" if where else f"{self.path}: {reason}")


@dataclass(frozen=True)
class TopicInfo:
    """One channel: its topic (as recorded, usually fully qualified), type and encodings."""

    topic: str
    type_name: str
    message_encoding: str
    schema_encoding: str
    metadata: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class BagMessage:
    """One message record.  Times are nanoseconds since the Unix epoch.

    ``log_time`` is when the recorder received it (what replays follow); ``value`` is the
    decoded message (attributes like an rclpy message) or None when its schema is not
    ``ros2msg``; ``data`` is the CDR bytes, republished as they are by live replay.
    """

    index: int  # position in the file, 0-based
    where: str  # e.g. "message 3 (chunk at byte 1234)"
    topic: str
    type_name: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes
    value: Any = None


@dataclass(frozen=True)
class Bag:
    """A whole bag in memory (our bags are small): messages sorted by log time, then file order."""

    path: Path
    profile: str
    library: str
    topics: dict[str, TopicInfo]
    messages: list[BagMessage]
    metadata: dict[str, dict[str, str]]

    @property
    def start_time(self) -> int | None:
        return self.messages[0].log_time if self.messages else None


# --- reading -----------------------------------------------------------------------------

def _mcap():
    try:
        from mcap import exceptions, records, stream_reader
        from mcap_ros2.decoder import DecoderFactory
    except ImportError as exc:  # pragma: no cover - the 'bags' extra is part of 'all'
        raise BagError("<mcap>", "", f"the MCAP libraries are not installed ({exc}); "
                       "install wbt_ros[bags]") from None
    return exceptions, records, stream_reader, DecoderFactory


def read_bag(path: str | os.PathLike, decode: bool | Callable[[str], bool] = True) -> Bag:
    """Read and check every record of ``path``; raise :class:`BagError` naming the first bad one.

    The whole file is validated (magic, record framing, chunk and data CRCs, schema and
    channel references, CDR decoding of every ``ros2msg`` message) before anything is
    returned, so a caller never acts on the first half of a broken file.  ``decode`` may be
    a predicate on the topic name: messages of other topics keep ``value=None`` and their
    schemas need not be parseable (replay only reads the node's inputs).
    """
    exceptions, records, stream_reader, DecoderFactory = _mcap()
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise BagError(path, "", "no such file") from None
    except IsADirectoryError:
        raise BagError(path, "", "is a directory (give the .mcap file itself)") from None
    except OSError as exc:
        raise BagError(path, "", f"cannot read ({exc.strerror})") from None
    if len(raw) < 8 or raw[:8] != b"\x89MCAP0\r\n":
        raise BagError(path, "byte 0", "not an MCAP file (bad magic)")

    stream = io.BytesIO(raw)
    reader = stream_reader.StreamReader(stream, emit_chunks=True, validate_crcs=True)
    header = None
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    raw_messages: list[tuple[int, str, Any]] = []
    metadata: dict[str, dict[str, str]] = {}
    saw_footer = False
    record_no, offset = 0, 8

    def add(rec, where):
        nonlocal header
        if isinstance(rec, records.Header):
            header = rec
        elif isinstance(rec, records.Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, records.Channel):
            if rec.schema_id != 0 and rec.schema_id not in schemas:
                raise BagError(path, where, f"channel {rec.topic!r} refers to unknown schema id {rec.schema_id}")
            channels[rec.id] = rec
        elif isinstance(rec, records.Message):
            if rec.channel_id not in channels:
                raise BagError(path, where, f"message refers to unknown channel id {rec.channel_id}")
            raw_messages.append((len(raw_messages), where, rec))
        elif isinstance(rec, records.Metadata):
            metadata[rec.name] = dict(rec.metadata)

    it = reader.records
    while True:
        where = f"record {record_no} at byte {offset}"
        try:
            rec = next(it)
        except StopIteration:
            break
        except (exceptions.EndOfFile, struct.error):  # a short read: the file stops mid-record
            raise BagError(path, where, f"truncated (file ends at byte {len(raw)} inside this record; "
                           "was the recording interrupted?)") from None
        except (exceptions.McapError, stream_reader.CRCValidationError, ValueError,
                UnicodeDecodeError, zlib.error) as exc:
            raise BagError(path, where, f"corrupt ({exc})") from None
        if isinstance(rec, records.Chunk):
            try:
                inner = stream_reader.breakup_chunk(rec, validate_crc=True)
            except (exceptions.McapError, stream_reader.CRCValidationError, struct.error, ValueError,
                    UnicodeDecodeError) as exc:
                raise BagError(path, f"chunk ({where})", f"corrupt ({exc})") from None
            for k, chunk_rec in enumerate(inner):
                add(chunk_rec, f"message {len(raw_messages)} (chunk at byte {offset})"
                    if isinstance(chunk_rec, records.Message) else f"record {k} in chunk at byte {offset}")
        else:
            add(rec, where if not isinstance(rec, records.Message) else f"message {len(raw_messages)} ({where})")
            saw_footer = saw_footer or isinstance(rec, records.Footer)
        record_no += 1
        offset = stream.tell()
    if not saw_footer:  # pragma: no cover - StreamReader stops only at the footer
        raise BagError(path, f"byte {offset}", "no footer (truncated)")
    if header is None:
        raise BagError(path, "byte 8", "no header record")

    factory = DecoderFactory() if decode else None
    wanted = decode if callable(decode) else (lambda topic: True)
    topics: dict[str, TopicInfo] = {}
    for ch in channels.values():
        schema = schemas.get(ch.schema_id)
        info = TopicInfo(ch.topic, schema.name if schema else "", ch.message_encoding,
                         schema.encoding if schema else "", dict(ch.metadata))
        seen = topics.get(ch.topic)
        if seen is None:
            topics[ch.topic] = info
        elif (seen.type_name, seen.message_encoding, seen.schema_encoding) != \
                (info.type_name, info.message_encoding, info.schema_encoding) and wanted(ch.topic):
            # One topic, one type: a second channel of another type would be read with the
            # wrong meaning (an Int32 taken for a String), so name both and stop.
            raise BagError(path, f"topic {ch.topic!r}", f"has channels of two types, {seen.type_name or '(none)'} "
                           f"and {info.type_name or '(none)'}; one topic must carry one type")
    decoders: dict[int, Callable[[bytes], Any] | None] = {}
    messages = []
    for index, where, rec in raw_messages:
        ch = channels[rec.channel_id]
        schema = schemas.get(ch.schema_id)
        value = None
        if factory is not None and schema is not None and ch.message_encoding == MESSAGE_ENCODING \
                and schema.encoding == SCHEMA_ENCODING and wanted(ch.topic):
            if ch.schema_id not in decoders:
                try:
                    decoders[ch.schema_id] = factory.decoder_for(ch.message_encoding, schema)
                except Exception as exc:  # the vendored msg parser raises assorted errors
                    raise BagError(path, f"schema {schema.name!r} (topic {ch.topic!r})",
                                   f"cannot parse ros2msg definition ({exc})") from None
            try:
                value = decoders[ch.schema_id](rec.data)
            except Exception as exc:  # CDR decoding of short/garbled data
                raise BagError(path, f"{where} on {ch.topic!r}",
                               f"cannot decode as {schema.name} ({type(exc).__name__}: {exc})") from None
        messages.append(BagMessage(index, where, ch.topic, schema.name if schema else "", rec.log_time,
                                   rec.publish_time, rec.sequence, bytes(rec.data), value))
    messages.sort(key=lambda m: (m.log_time, m.index))
    return Bag(path, header.profile, header.library, topics, messages, metadata)


# --- writing -----------------------------------------------------------------------------

class BagWriter:
    """Write a rosbag2-compatible MCAP file atomically.

    ``add_topic`` once per topic, then ``write`` (a message object or dict, encoded to CDR
    here) or ``write_raw`` (CDR bytes as received by a raw rclpy subscription).  ``close()``
    finishes the summary/index, fsyncs and links the file into place; ``abort()`` (or an
    exception inside ``with``) removes the temporary file.  Refuses an existing target.
    """

    def __init__(self, path: str | os.PathLike, library: str = LIBRARY, chunk_size: int = 1024 * 1024):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists; refusing to overwrite it (choose another name "
                                  "or remove it first)")
        if not self.path.parent.is_dir():
            raise BagError(self.path, "", f"directory {self.path.parent} does not exist")
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent)
        self._tmp = Path(tmp)
        self._file = os.fdopen(fd, "wb")
        # rosbag2's defaults: chunked and indexed, no compression.
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._writer.start(profile=PROFILE, library=library)
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._encoders: dict[str, Callable[[Any], bytes]] = {}
        self._open = True
        self.message_count = 0

    def add_topic(self, topic: str, type_name: str, depth: int = 10, transient_local: bool = False) -> None:
        if topic in self._channels:
            if self._channels[topic][1] != type_name:
                raise BagError(self.path, f"topic {topic!r}", f"already added with type {self._channels[topic][1]}")
            return
        if type_name not in self._schema_ids:
            try:
                text = full_definition(type_name)
            except UnknownMessageType:
                raise BagError(self.path, f"topic {topic!r}", f"no ros2msg definition known for {type_name}") from None
            self._schema_ids[type_name] = self._writer.register_schema(type_name, SCHEMA_ENCODING, text.encode())
        channel_id = self._writer.register_channel(
            topic, MESSAGE_ENCODING, self._schema_ids[type_name],
            {"offered_qos_profiles": offered_qos_profiles(depth, transient_local)})
        self._channels[topic] = (channel_id, type_name)

    def _encoder(self, type_name: str) -> Callable[[Any], bytes]:
        if type_name not in self._encoders:
            from mcap_ros2._dynamic import serialize_dynamic  # what mcap_ros2.writer uses

            self._encoders[type_name] = serialize_dynamic(type_name, full_definition(type_name))[type_name]
        return self._encoders[type_name]

    def write(self, topic: str, message: Any, log_time: int, publish_time: int | None = None,
              sequence: int = 0) -> None:
        """Encode ``message`` (object with the type's fields, or a dict) and append it."""
        if topic not in self._channels:
            raise BagError(self.path, f"topic {topic!r}", "add_topic() first")
        try:
            data = self._encoder(self._channels[topic][1])(message)
        except Exception as exc:
            raise BagError(self.path, f"topic {topic!r}", f"cannot encode {message!r} ({exc})") from None
        self.write_raw(topic, data, log_time, publish_time, sequence)

    def write_raw(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
                  sequence: int = 0) -> None:
        if not self._open:
            raise BagError(self.path, "", "writer is closed")
        if topic not in self._channels:
            raise BagError(self.path, f"topic {topic!r}", "add_topic() first")
        self._writer.add_message(self._channels[topic][0], int(log_time), bytes(data),
                                 int(log_time if publish_time is None else publish_time), int(sequence))
        self.message_count += 1

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def close(self) -> Path:
        """Finish the file and put it in place (refusing a target that appeared meanwhile)."""
        if not self._open:
            return self.path
        self._open = False
        try:
            self._writer.add_metadata(*ROSBAG2_METADATA)
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.chmod(self._tmp, 0o644)
            os.link(self._tmp, self.path)  # fails if the target exists: never overwrites
        except BaseException:
            self._discard()
            raise
        self._tmp.unlink()
        return self.path

    def _discard(self) -> None:
        try:
            self._file.close()
        except OSError:
            pass
        self._tmp.unlink(missing_ok=True)

    def abort(self) -> None:
        if self._open:
            self._open = False
            self._discard()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
