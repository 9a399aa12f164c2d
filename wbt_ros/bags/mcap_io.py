"""Reading and writing ROS 2 bags in MCAP, the format rosbag2 writes by default.

The writer and the reader mirror each other: :class:`BagWriter` writes one MCAP file as
Jazzy's rosbag2 does: the ``ros2`` profile, ``cdr`` messages, ``ros2msg`` schemas (full
rosbag2 dependency text, see :mod:`.ros2msg`), per channel the ``offered_qos_profiles`` and
``topic_type_hash`` (RIHS01, :mod:`.type_hash`) metadata, and the ``rosbag2`` record with the
bag's ``serialized_metadata``; :class:`BagFolderWriter` writes a rosbag2 bag *folder*
(``NAME/NAME_0.mcap`` + ``metadata.yaml``, :mod:`.rosbag2_metadata`).  :func:`read_bag`
reads a bag folder or a bare MCAP file of that profile (ours, ``ros2 bag record -s mcap``,
Foxglove) into plain dataclasses.

Errors are :class:`BagError`: one line naming the file, the record (index and byte offset)
and what is wrong.  Reading never needs a ROS graph or rclpy.  Writing goes to a temporary
file beside the target and is linked into place only when the file is complete, so a crash
never leaves a half-written bag under the requested name and an existing file is never
overwritten.
"""

from __future__ import annotations

import io
import itertools
import os
import shutil
import struct
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import rosbag2_metadata as r2
from .ros2msg import UnknownMessageType, full_definition, offered_qos_profiles, qos_profile
from .type_hash import type_hash

try:  # the optional 'bags' extra: without it this module still loads (callers catch BagError) and
    # reading or writing a bag says what to install
    from mcap import exceptions, stream_reader
    from mcap import records as mcap_records
    from mcap.writer import CompressionType, Writer
    from mcap_ros2._dynamic import serialize_dynamic  # what mcap_ros2.writer uses; pinned by tests/test_private_apis.py
    from mcap_ros2.decoder import DecoderFactory
except ImportError as exc:
    _MCAP_MISSING: str | None = str(exc)
else:
    _MCAP_MISSING = None

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
LIBRARY = "wbt_ros.bags"
MAGIC = b"\x89MCAP0\r\n"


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


# --- writing -----------------------------------------------------------------------------


class _FinishedOnSuccess:
    """``with``: ``close()`` (put the bag in place) on success, ``abort()`` on an exception."""

    def close(self) -> Path:
        raise NotImplementedError

    def abort(self) -> None:
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class BagWriter(_FinishedOnSuccess):
    """Write a rosbag2-compatible MCAP file atomically.

    ``add_topic`` once per topic, then ``write`` (a message object or dict, encoded to CDR
    here) or ``write_raw`` (CDR bytes as received by a raw rclpy subscription).  ``close()``
    finishes the summary/index, fsyncs and links the file into place; ``abort()`` (or an
    exception inside ``with``) removes the temporary file.  Refuses an existing target.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        library: str = LIBRARY,
        chunk_size: int = 1024 * 1024,
        custom_data: dict[str, str] | None = None,
    ):
        _require_mcap(path)
        self.path = Path(path)
        self.custom_data = dict(custom_data or {})
        self.stats = r2.FileStats(self.path.name)
        self._first: int | None = None  # log times (ns) of the earliest and latest message
        self._last: int | None = None
        if self.path.exists():
            raise FileExistsError(
                f"{self.path} exists; refusing to overwrite it (choose another name or remove it first)"
            )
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
        digest = type_hash(type_name)
        channel_id = self._writer.register_channel(
            topic,
            MESSAGE_ENCODING,
            self._schema_ids[type_name],
            {"offered_qos_profiles": offered_qos_profiles(depth, transient_local), "topic_type_hash": digest},
        )
        self._channels[topic] = (channel_id, type_name)
        self.stats.topics[topic] = r2.TopicStats(topic, type_name, [qos_profile(depth, transient_local)], digest)

    def _encoder(self, type_name: str) -> Callable[[Any], bytes]:
        if type_name not in self._encoders:
            self._encoders[type_name] = serialize_dynamic(type_name, full_definition(type_name))[type_name]
        return self._encoders[type_name]

    def write(
        self, topic: str, message: Any, log_time: int, publish_time: int | None = None, sequence: int = 0
    ) -> None:
        """Encode ``message`` (object with the type's fields, or a dict) and append it."""
        if topic not in self._channels:
            raise BagError(self.path, f"topic {topic!r}", "add_topic() first")
        try:
            data = self._encoder(self._channels[topic][1])(message)
        except Exception as exc:
            raise BagError(self.path, f"topic {topic!r}", f"cannot encode {message!r} ({exc})") from None
        self.write_raw(topic, data, log_time, publish_time, sequence)

    def write_raw(
        self, topic: str, data: bytes, log_time: int, publish_time: int | None = None, sequence: int = 0
    ) -> None:
        if not self._open:
            raise BagError(self.path, "", "writer is closed")
        if topic not in self._channels:
            raise BagError(self.path, f"topic {topic!r}", "add_topic() first")
        self._writer.add_message(
            self._channels[topic][0],
            int(log_time),
            bytes(data),
            int(log_time if publish_time is None else publish_time),
            int(sequence),
        )
        self.message_count += 1
        self.stats.topics[topic].message_count += 1
        self._first = int(log_time) if self._first is None else min(self._first, int(log_time))
        self._last = int(log_time) if self._last is None else max(self._last, int(log_time))

    def bag_metadata(self) -> dict[str, Any]:
        """rosbag2's BagMetadata for what has been written so far (this file alone)."""
        self.stats.message_count = self.message_count
        self.stats.starting_time = self._first or 0
        self.stats.duration = (self._last - self._first) if self._first is not None and self._last is not None else 0
        return r2.bag_metadata(self.stats, self.custom_data)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def close(self) -> Path:
        """Finish the file and put it in place (refusing a target that appeared meanwhile)."""
        if not self._open:
            return self.path
        self._open = False
        try:
            self._writer.add_metadata(r2.RECORD_NAME, {r2.RECORD_KEY: r2.serialized_metadata(self.bag_metadata())})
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


class BagFolderWriter(_FinishedOnSuccess):
    """Write a rosbag2 bag folder ``NAME/`` (``NAME_0.mcap`` + ``metadata.yaml``) atomically.

    Same interface as :class:`BagWriter`.  Everything is written into a hidden temporary
    folder beside the target, which is renamed to ``NAME`` only when complete; an existing
    ``NAME`` (file or folder) is refused and never overwritten.
    """

    def __init__(self, path: str | os.PathLike, library: str = LIBRARY, custom_data: dict[str, str] | None = None):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(
                f"{self.path} exists; refusing to overwrite it (choose another name or remove it first)"
            )
        if not self.path.parent.is_dir():
            raise BagError(self.path, "", f"directory {self.path.parent} does not exist")
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent))
        try:
            self._file = BagWriter(self._tmp / f"{self.path.name}_0.mcap", library, custom_data=custom_data)
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        self.add_topic, self.write, self.write_raw = self._file.add_topic, self._file.write, self._file.write_raw
        self.add_metadata = self._file.add_metadata
        self._open = True

    @property
    def message_count(self) -> int:
        return self._file.message_count

    def close(self) -> Path:
        if not self._open:
            return self.path
        self._open = False
        try:
            self._file.close()
            meta = self._tmp / r2.METADATA_FILE
            with open(meta, "w", encoding="utf-8") as fh:
                fh.write(r2.metadata_yaml(self._file.bag_metadata()))
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(self._tmp, 0o755)
            if self.path.exists():
                raise FileExistsError(f"{self.path} appeared while recording; the bag is left in {self._tmp}")
            os.rename(self._tmp, self.path)
        except FileExistsError:
            raise
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        return self.path

    def abort(self) -> None:
        if self._open:
            self._open = False
            self._file.abort()
            shutil.rmtree(self._tmp, ignore_errors=True)


def open_writer(path: str | os.PathLike, **kwargs) -> BagWriter | BagFolderWriter:
    """A bare MCAP file for a name ending in ``.mcap``, else a rosbag2 bag folder."""
    return BagWriter(path, **kwargs) if str(path).endswith(".mcap") else BagFolderWriter(path, **kwargs)
