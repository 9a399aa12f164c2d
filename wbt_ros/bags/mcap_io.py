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
import os
import shutil
import struct
import tempfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from . import rosbag2_metadata as r2
from .ros2msg import UnknownMessageType, full_definition, offered_qos_profiles, qos_profile
from .type_hash import type_hash

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
LIBRARY = "wbt_ros.bags"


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
    path = Path(path)
    if path.is_dir():
        return _read_folder(path, decode)
    return _read_file(path, decode)


def _read_folder(path: Path, decode) -> Bag:
    """A rosbag2 bag folder: ``metadata.yaml`` and every file it lists, checked against it."""
    try:
        meta = r2.read_metadata(path)
    except r2.MetadataError as exc:
        raise BagError(path, "", str(exc)) from None
    topics: dict[str, TopicInfo] = {}
    messages: list[BagMessage] = []
    metadata: dict[str, dict[str, str]] = {}
    profile = library = ""
    for name in meta["relative_file_paths"]:
        file_path = path / Path(name).name  # rosbag2 resolves them inside the folder
        if not file_path.is_file():
            raise BagError(path / r2.METADATA_FILE, "relative_file_paths", f"lists {name}, which does not exist")
        part = _read_file(file_path, decode)
        profile, library = profile or part.profile, library or part.library
        topics.update(part.topics)
        metadata.update(part.metadata)
        offset = len(messages)
        messages += [BagMessage(m.index + offset, f"{file_path.name}: {m.where}", m.topic, m.type_name, m.log_time,
                                m.publish_time, m.sequence, m.data, m.value) for m in part.messages]
    if len(messages) != meta["message_count"]:
        raise BagError(path / r2.METADATA_FILE, "message_count",
                       f"says {meta['message_count']} message(s), the files hold {len(messages)}")
    for entry in meta["topics_with_message_count"]:
        name = entry.get("topic_metadata", {}).get("name")
        if name not in topics:
            raise BagError(path / r2.METADATA_FILE, f"topic {name!r}", "is in metadata.yaml but in no file")
    messages.sort(key=lambda m: (m.log_time, m.index))
    return Bag(path, profile, library, topics, messages, metadata)


def _read_file(path: Path, decode) -> Bag:
    exceptions, records, stream_reader, DecoderFactory = _mcap()
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise BagError(path, "", "no such file or folder") from None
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

    def __init__(self, path: str | os.PathLike, library: str = LIBRARY, chunk_size: int = 1024 * 1024,
                 custom_data: dict[str, str] | None = None):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.custom_data = dict(custom_data or {})
        self.stats = r2.FileStats(self.path.name)
        self._first = self._last = None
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
        digest = type_hash(type_name)
        channel_id = self._writer.register_channel(
            topic, MESSAGE_ENCODING, self._schema_ids[type_name],
            {"offered_qos_profiles": offered_qos_profiles(depth, transient_local), "topic_type_hash": digest})
        self._channels[topic] = (channel_id, type_name)
        self.stats.topics[topic] = r2.TopicStats(topic, type_name, [qos_profile(depth, transient_local)], digest)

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
        self.stats.topics[topic].message_count += 1
        self._first = int(log_time) if self._first is None else min(self._first, int(log_time))
        self._last = int(log_time) if self._last is None else max(self._last, int(log_time))

    def bag_metadata(self) -> dict[str, Any]:
        """rosbag2's BagMetadata for what has been written so far (this file alone)."""
        self.stats.message_count = self.message_count
        self.stats.starting_time = self._first or 0
        self.stats.duration = (self._last - self._first) if self._first is not None else 0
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

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class BagFolderWriter:
    """Write a rosbag2 bag folder ``NAME/`` (``NAME_0.mcap`` + ``metadata.yaml``) atomically.

    Same interface as :class:`BagWriter`.  Everything is written into a hidden temporary
    folder beside the target, which is renamed to ``NAME`` only when complete; an existing
    ``NAME`` (file or folder) is refused and never overwritten.
    """

    def __init__(self, path: str | os.PathLike, library: str = LIBRARY, custom_data: dict[str, str] | None = None):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists; refusing to overwrite it (choose another name "
                                  "or remove it first)")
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

    def __enter__(self) -> "BagFolderWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def open_writer(path: str | os.PathLike, **kwargs) -> BagWriter | BagFolderWriter:
    """A bare MCAP file for a name ending in ``.mcap``, else a rosbag2 bag folder."""
    return BagWriter(path, **kwargs) if str(path).endswith(".mcap") else BagFolderWriter(path, **kwargs)
