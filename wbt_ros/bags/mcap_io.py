"""Reading ROS 2 bags in MCAP, the format rosbag2 writes by default.

:func:`read_bag` reads a rosbag2 bag folder (``NAME/metadata.yaml`` + the files it lists,
:mod:`.rosbag2_metadata`) or a bare MCAP file of the ``ros2`` profile (ours,
``ros2 bag record -s mcap``, Foxglove) into plain dataclasses, with the ``mcap`` library and
``mcap_ros2``'s CDR decoders.  Writing is :mod:`.bag_writer` (on ``rosbags``);
``BagWriter``, ``BagFolderWriter`` and ``open_writer`` are importable from here too, loaded
on first use so that reading never imports rosbags.

Errors are :class:`BagError`: one line naming the file, the record (index and byte offset)
and what is wrong.  Reading never needs a ROS graph or rclpy.
"""

from __future__ import annotations

import io
import itertools
import os
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import rosbag2_metadata as r2

try:  # the optional 'bags' extra: without it this module still loads (callers catch BagError) and
    # reading or writing a bag says what to install
    from mcap import exceptions, stream_reader
    from mcap import records as mcap_records
    from mcap_ros2.decoder import DecoderFactory
except ImportError as exc:
    _MCAP_MISSING: str | None = str(exc)
else:
    _MCAP_MISSING = None

MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
MAGIC = b"\x89MCAP0\r\n"
#: The writer's names, re-exported on first use (they import rosbags; reading does not).
_WRITER_NAMES = ("BagWriter", "BagFolderWriter", "open_writer")


def __getattr__(name: str) -> Any:
    if name in _WRITER_NAMES:
        from . import bag_writer

        return getattr(bag_writer, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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


# --- reading -----------------------------------------------------------------------------


def read_bag(path: str | os.PathLike, decode: bool | Callable[[str], bool] = True) -> Bag:
    """Read and check every record of ``path``; raise :class:`BagError` naming the first bad one.

    The whole file is validated before anything is returned, so a caller never acts on the
    first half of a broken file: the mcap library checks the magic, the record framing and the
    chunk and data-section CRCs; this module adds what it leaves to its message readers (schema
    and channel references, a header, one type per topic) and the CDR decoding of every
    ``ros2msg`` message.  ``decode`` may be a predicate on the topic name: messages of other
    topics keep ``value=None`` and their schemas need not be parseable (replay only reads the
    node's inputs).
    """
    path = Path(path)
    if path.is_dir():
        return _read_folder(path, decode)
    return _read_file(path, decode)


def _read_folder(path: Path, decode: bool | Callable[[str], bool]) -> Bag:
    """A rosbag2 bag folder: ``metadata.yaml`` and every file it lists, checked against it."""
    try:
        meta = r2.read_metadata(path)
    except r2.MetadataError as exc:
        raise BagError(path, "", str(exc)) from None
    meta_file = path / r2.METADATA_FILE
    parts = []
    for name in meta["relative_file_paths"]:
        file_path = path / Path(name).name  # rosbag2 resolves them inside the folder
        if not file_path.is_file():
            raise BagError(meta_file, "relative_file_paths", f"lists {name}, which does not exist")
        parts.append(_read_file(file_path, decode))
    messages = [
        replace(m, index=m.index + offset, where=f"{part.path.name}: {m.where}")
        for part, offset in zip(parts, _offsets(parts))
        for m in part.messages
    ]
    if len(messages) != meta["message_count"]:
        raise BagError(
            meta_file, "message_count", f"says {meta['message_count']} message(s), the files hold {len(messages)}"
        )
    topics = {name: info for part in parts for name, info in part.topics.items()}
    for entry in meta["topics_with_message_count"]:
        name = entry.get("topic_metadata", {}).get("name")
        if name not in topics:
            raise BagError(meta_file, f"topic {name!r}", "is in metadata.yaml but in no file")
    messages.sort(key=lambda m: (m.log_time, m.index))
    profile = next((p.profile for p in parts if p.profile), "")
    library = next((p.library for p in parts if p.library), "")
    return Bag(path, profile, library, topics, messages, {k: v for p in parts for k, v in p.metadata.items()})


def _offsets(parts: list[Bag]) -> list[int]:
    """Where each file's messages start in the folder's file-order numbering."""
    offsets, total = [], 0
    for part in parts:
        offsets.append(total)
        total += len(part.messages)
    return offsets


def _require_mcap(path: str | os.PathLike) -> None:
    if _MCAP_MISSING is not None:
        raise BagError(path, "", f"the MCAP libraries are not installed ({_MCAP_MISSING}); install wbt_ros[bags]")


def _read_file(path: Path, decode: bool | Callable[[str], bool]) -> Bag:
    _require_mcap(path)
    content = _Content(path)
    for where, record in _records(path, _file_bytes(path)):
        content.add(where, record)
    if content.header is None:
        raise BagError(path, "byte 8", "no header record")
    wanted = decode if callable(decode) else (lambda topic: True)
    topics = _topics(path, content, wanted)
    messages = _messages(content, _Decoders(path) if decode else None, wanted)
    messages.sort(key=lambda m: (m.log_time, m.index))
    return Bag(path, content.header.profile, content.header.library, topics, messages, content.metadata)


def _file_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise BagError(path, "", "no such file or folder") from None
    except OSError as exc:
        raise BagError(path, "", f"cannot read ({exc.strerror})") from None


def _records(path: Path, raw: bytes) -> Iterator[tuple[str, Any]]:
    """Every record with where it stands, chunks opened; the mcap library's faults as BagErrors.

    Chunks are opened here (``emit_chunks``) rather than by the stream reader so that a record
    inside one is named by its chunk's byte offset; the library still does the checking.
    """
    stream = io.BytesIO(raw)
    reader = stream_reader.StreamReader(stream, emit_chunks=True, validate_crcs=True)
    records = reader.records
    n_messages = 0
    for record_no in itertools.count():
        offset = max(stream.tell(), len(MAGIC))
        where = f"record {record_no} at byte {offset}"
        try:
            record = next(records)
        except StopIteration:
            return
        except (exceptions.EndOfFile, struct.error):  # a short read (of a field, or of nothing at all)
            if len(raw) < len(MAGIC):
                raise BagError(path, "byte 0", "not an MCAP file (shorter than the MCAP magic)") from None
            raise BagError(
                path,
                where,
                f"truncated (file ends at byte {len(raw)} inside this record; was the recording interrupted?)",
            ) from None
        except exceptions.InvalidMagic:
            if not record_no:
                raise BagError(path, "byte 0", "not an MCAP file (bad magic)") from None
            raise BagError(path, f"byte {offset}", "bad closing magic after the footer (damaged?)") from None
        except (exceptions.McapError, ValueError) as exc:  # CRC mismatch, bad lengths, bad UTF-8
            raise BagError(path, where, f"corrupt ({exc})") from None
        if not isinstance(record, mcap_records.Chunk):
            if isinstance(record, mcap_records.Message):
                where, n_messages = f"message {n_messages} ({where})", n_messages + 1
            yield where, record
            continue
        try:
            inner = stream_reader.breakup_chunk(record, validate_crc=True)
        except Exception as exc:  # the library's faults and the zstd/lz4 decompressors' own errors
            raise BagError(path, f"chunk ({where})", f"corrupt ({exc})") from None
        for k, chunk_record in enumerate(inner):
            if isinstance(chunk_record, mcap_records.Message):
                yield f"message {n_messages} (chunk at byte {offset})", chunk_record
                n_messages += 1
            else:
                yield f"record {k} in chunk at byte {offset}", chunk_record


class _Content:
    """The records of one file by kind, with the references the mcap stream reader leaves to us."""

    def __init__(self, path: Path):
        self.path = path
        self.header: Any = None
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self.messages: list[tuple[int, str, Any]] = []  # (file order, where, record)
        self.metadata: dict[str, dict[str, str]] = {}

    def add(self, where: str, record: Any) -> None:
        if isinstance(record, mcap_records.Header):
            self.header = record
        elif isinstance(record, mcap_records.Schema):
            self.schemas[record.id] = record
        elif isinstance(record, mcap_records.Channel):
            if record.schema_id != 0 and record.schema_id not in self.schemas:
                raise BagError(
                    self.path, where, f"channel {record.topic!r} refers to unknown schema id {record.schema_id}"
                )
            self.channels[record.id] = record
        elif isinstance(record, mcap_records.Message):
            if record.channel_id not in self.channels:
                raise BagError(self.path, where, f"message refers to unknown channel id {record.channel_id}")
            self.messages.append((len(self.messages), where, record))
        elif isinstance(record, mcap_records.Metadata):
            self.metadata[record.name] = dict(record.metadata)

    def schema_of(self, channel: Any) -> Any:
        return self.schemas.get(channel.schema_id)


def _topics(path: Path, content: _Content, wanted: Callable[[str], bool]) -> dict[str, TopicInfo]:
    """One entry a topic; a wanted topic with channels of two types is refused (it would be read
    with the wrong meaning, an Int32 taken for a String)."""
    topics: dict[str, TopicInfo] = {}
    for channel in content.channels.values():
        schema = content.schema_of(channel)
        info = TopicInfo(
            channel.topic,
            schema.name if schema else "",
            channel.message_encoding,
            schema.encoding if schema else "",
            dict(channel.metadata),
        )
        seen = topics.setdefault(channel.topic, info)
        kind = (info.type_name, info.message_encoding, info.schema_encoding)
        if (seen.type_name, seen.message_encoding, seen.schema_encoding) != kind and wanted(channel.topic):
            raise BagError(
                path,
                f"topic {channel.topic!r}",
                f"has channels of two types, "
                f"{seen.type_name or '(none)'} and {info.type_name or '(none)'}; "
                "one topic must carry one type",
            )
    return topics


def _messages(content: _Content, decoders: _Decoders | None, wanted: Callable[[str], bool]) -> list[BagMessage]:
    """The message records, decoded where ``decoders`` are given and the topic is wanted."""
    messages = []
    for index, where, record in content.messages:
        channel = content.channels[record.channel_id]
        schema = content.schema_of(channel)
        value = None
        if (
            decoders is not None
            and schema is not None
            and channel.message_encoding == MESSAGE_ENCODING
            and schema.encoding == SCHEMA_ENCODING
            and wanted(channel.topic)
        ):
            value = decoders.decode(channel, schema, where, record.data)
        messages.append(
            BagMessage(
                index,
                where,
                channel.topic,
                schema.name if schema else "",
                record.log_time,
                record.publish_time,
                record.sequence,
                bytes(record.data),
                value,
            )
        )
    return messages


class _Decoders:
    """mcap_ros2's CDR decoders, one a schema, built on first use; faults as one-line BagErrors."""

    def __init__(self, path: Path):
        self.path = path
        self.factory = DecoderFactory()
        self.by_schema: dict[int, Callable[[bytes], Any]] = {}

    def decode(self, channel: Any, schema: Any, where: str, data: bytes) -> Any:
        if schema.id not in self.by_schema:
            try:
                decoder = self.factory.decoder_for(channel.message_encoding, schema)
            except Exception as exc:  # the vendored msg parser raises assorted errors
                raise BagError(
                    self.path,
                    f"schema {schema.name!r} (topic {channel.topic!r})",
                    f"cannot parse ros2msg definition ({exc})",
                ) from None
            if decoder is None:  # only for encodings other than cdr/ros2msg, which are not decoded
                raise BagError(self.path, f"schema {schema.name!r} (topic {channel.topic!r})", "no CDR decoder")
            self.by_schema[schema.id] = decoder
        try:
            return self.by_schema[schema.id](data)
        except Exception as exc:  # CDR decoding of short/garbled data
            raise BagError(
                self.path,
                f"{where} on {channel.topic!r}",
                f"cannot decode as {schema.name} ({type(exc).__name__}: {exc})",
            ) from None
