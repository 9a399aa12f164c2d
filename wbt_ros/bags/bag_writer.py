"""Writing bags: a rosbag2 bag folder, or one MCAP file, put in place only when complete.

The rosbag2 side is ``rosbags``' writer (``rosbags.rosbag2.Writer``, metadata version 9): the
folder, ``metadata.yaml`` (the BagMetadata key tree ``ros2 bag info`` reads), each topic's type,
``cdr``, offered QoS and RIHS01 type hash, and the schema texts, from the type store of
:mod:`.message_types`.  The MCAP file is written by our storage plugin (:mod:`.mcap_storage`:
why, there).  What stays ours here is what rosbags does not do: writing beside the target
under a hidden temporary name and renaming into place only when the bag is complete (a crash
never leaves a half-written bag under the requested name, an existing file or folder is never
overwritten), a bare ``.mcap`` file, and encoding plain dicts.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .mcap_io import BagError
from .rosbag2_metadata import METADATA_FILE

try:  # the optional 'bags' extra: without it this module still loads and writing says what to install
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    from .mcap_storage import McapStorage, with_ros_distro
    from .message_types import UnknownMessageType, encoder, typestore
except ImportError as exc:
    _MISSING: str | None = str(exc)
else:
    _MISSING = None

LIBRARY = "wbt_ros.bags"
#: RMW_DURATION_INFINITE as rosbag2 writes it (what a publisher with default QoS offers): (sec, nsec).
INFINITE = (9223372036, 854775807)


def qos_profile(depth: int = 10, transient_local: bool = False) -> Qos:
    """What one reliable keep-last publisher of ``depth`` offers (transient local if latched)."""
    infinite = QosTime(*INFINITE)
    return Qos(
        QosHistory.KEEP_LAST,
        int(depth),
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        infinite,
        infinite,
        QosLiveliness.AUTOMATIC,
        infinite,
        False,
    )


def _refuse_existing(path: Path) -> None:
    if _MISSING is not None:
        raise BagError(path, "", f"the bag libraries are not installed ({_MISSING}); install wbt_ros[bags]")
    if path.exists():
        raise FileExistsError(f"{path} exists; refusing to overwrite it (choose another name or remove it first)")
    if not path.parent.is_dir():
        raise BagError(path, "", f"directory {path.parent} does not exist")


class _AtomicBag:
    """A bag written in a hidden ``.NAME.*.partial`` folder beside ``path``.

    ``add_topic`` once per topic, then ``write`` (a message object or dict, encoded to CDR
    here) or ``write_raw`` (CDR bytes as received by a raw rclpy subscription).  ``close()``
    finishes it and puts it in place; ``abort()`` (or an exception inside ``with``) removes it.
    """

    def __init__(self, path: Path, file_name: str, library: str, chunk_size: int, custom_data: dict | None):
        self.path = path
        _refuse_existing(path)
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent))
        folder = self._tmp / path.name
        # rosbags' Writer.open() would make the folder and its own MCAP storage; ours goes in its place.
        self._bag = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            for key, value in (custom_data or {}).items():
                self._bag.set_custom_data(str(key), str(value))
            folder.mkdir(mode=0o755)
            self._mcap = McapStorage(folder / file_name, library, chunk_size)
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        self._bag.storage = self._mcap
        self._connections: dict[str, Any] = {}
        self._encoders: dict[str, Callable[[Any], bytes]] = {}
        self._open = True
        self.message_count = 0

    def add_topic(
        self,
        topic: str,
        type_name: str,
        depth: int = 10,
        transient_local: bool = False,
        offered_qos: list[Qos] | None = None,
    ) -> None:
        """One channel; ``offered_qos``: what the topic's publishers offer (default: one reliable
        keep-last publisher of ``depth``, transient local if ``transient_local``)."""
        if topic in self._connections:
            if self._connections[topic].msgtype != type_name:
                raise BagError(
                    self.path, f"topic {topic!r}", f"already added with type {self._connections[topic].msgtype}"
                )
            return
        qos = [qos_profile(depth, transient_local)] if offered_qos is None else list(offered_qos)
        try:
            self._connections[topic] = self._bag.add_connection(
                topic, type_name, typestore=typestore(), offered_qos_profiles=qos
            )
        except (UnknownMessageType, KeyError):
            raise BagError(self.path, f"topic {topic!r}", f"no ros2msg definition known for {type_name}") from None

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def write(
        self, topic: str, message: Any, log_time: int, publish_time: int | None = None, sequence: int = 0
    ) -> None:
        """Encode ``message`` (object with the type's fields, or a dict) and append it."""
        if topic not in self._connections:
            raise BagError(self.path, f"topic {topic!r}", "add_topic() first")
        type_name = self._connections[topic].msgtype
        if type_name not in self._encoders:
            self._encoders[type_name] = encoder(type_name)
        try:
            data = self._encoders[type_name](message)
        except Exception as exc:
            raise BagError(self.path, f"topic {topic!r}", f"cannot encode {message!r} ({exc})") from None
        self.write_raw(topic, data, log_time, publish_time, sequence)

    def write_raw(
        self, topic: str, data: bytes, log_time: int, publish_time: int | None = None, sequence: int = 0
    ) -> None:
        if not self._open:
            raise BagError(self.path, "", "writer is closed")
        if topic not in self._connections:
            raise BagError(self.path, f"topic {topic!r}", "add_topic() first")
        self._mcap.next_message(publish_time, sequence)
        self._bag.write(self._connections[topic], int(log_time), bytes(data))
        self.message_count += 1

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record of our own in the MCAP file (e.g. ``wbt_recording``)."""
        self._mcap.add_metadata(name, data)

    def _finish(self) -> Path:
        """Close the rosbags writer (MCAP summary, ``metadata.yaml``); the finished folder."""
        self._open = False
        try:
            self._bag.close()
        except WriterError as exc:
            raise BagError(self.path, "", str(exc)) from None
        folder = self._bag.path
        meta = folder / METADATA_FILE
        meta.write_text(with_ros_distro(meta.read_text(encoding="utf-8")), encoding="utf-8")
        with open(meta, "rb") as fh:
            os.fsync(fh.fileno())
        return folder

    def _place(self, finished: Path) -> None:
        raise NotImplementedError

    def close(self) -> Path:
        """Finish the bag and put it in place (refusing a target that appeared meanwhile)."""
        if not self._open:
            return self.path
        try:
            self._place(self._finish())
        except FileExistsError:
            raise
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        shutil.rmtree(self._tmp, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        if self._open:
            self._open = False
            self._bag.abort()
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class BagFolderWriter(_AtomicBag):
    """A rosbag2 bag folder ``NAME/`` (``NAME_0.mcap`` + ``metadata.yaml``), renamed into place."""

    def __init__(self, path: str | os.PathLike, library: str = LIBRARY, custom_data: dict[str, str] | None = None):
        path = Path(path)
        super().__init__(path, f"{path.name}_0.mcap", library, 1024 * 1024, custom_data)

    def _place(self, finished: Path) -> None:
        if self.path.exists():
            raise FileExistsError(f"{self.path} appeared while recording; the bag is left in {finished}")
        os.rename(finished, self.path)


class BagWriter(_AtomicBag):
    """One MCAP file (it carries the bag's metadata in its ``rosbag2`` record), linked into place."""

    def __init__(
        self,
        path: str | os.PathLike,
        library: str = LIBRARY,
        chunk_size: int = 1024 * 1024,
        custom_data: dict[str, str] | None = None,
    ):
        path = Path(path)
        super().__init__(path, path.name, library, chunk_size, custom_data)

    def _place(self, finished: Path) -> None:
        try:
            os.link(finished / self.path.name, self.path)  # fails if the target exists: never overwrites
        except FileExistsError:
            raise FileExistsError(
                f"{self.path} appeared while recording; the bag is left in {finished / self.path.name}"
            ) from None


def open_writer(path: str | os.PathLike, **kwargs) -> BagWriter | BagFolderWriter:
    """A bare MCAP file for a name ending in ``.mcap``, else a rosbag2 bag folder."""
    return BagWriter(path, **kwargs) if str(path).endswith(".mcap") else BagFolderWriter(path, **kwargs)
