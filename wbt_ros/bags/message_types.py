"""The message types our bags carry, from ``rosbags``' type store: definitions, hashes, CDR.

``rosbags`` ships the ROS 2 Jazzy interfaces (``Stores.ROS2_JAZZY``); our ``wbt_msgs`` types are
registered from the interface package's own ``.msg`` files (the repository's
``interfaces/wbt_msgs/msg/``, or the install prefix's ``share/wbt_msgs/msg/``) with
``get_types_from_msg``, so a new message needs no copy of its text here.  From the store come
the ``ros2msg`` schema text a bag's channel carries (rosbag2's layout: the type's fields, then
each dependency after a line of 80 ``=`` and ``MSG: pkg/Type``), the RIHS01 type description
hash (REP 2011, what rosidl computes) and the CDR encoder.

The schema text is rosbags' (fields and constants, no comments), not the verbatim ``.msg``
files rosbag2 copies: every reader parses the fields, not the comments, and the hash is over
the fields only.  Only bag *writers* need this module (the recorder, the scenario tool); the
node and the bag reader do not import rosbags.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ..paths import REPO_ROOT

#: Primitive element types of arrays that rosbags' CDR encoder takes as numpy arrays.
_NUMPY_TYPES = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


class UnknownMessageType(KeyError):
    """A type neither the Jazzy store nor our interface files define."""


def _interface_dirs() -> list[Path]:
    """Where the wbt_msgs .msg files are: the repository (the source) or an install prefix."""
    return [REPO_ROOT / "interfaces" / "wbt_msgs" / "msg", Path(sys.prefix) / "share" / "wbt_msgs" / "msg"]


@cache
def typestore() -> Typestore:
    """Jazzy's interfaces plus ``wbt_msgs`` from its ``.msg`` files (built once a process)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for folder in _interface_dirs():
        if folder.is_dir():
            types: dict = {}
            for path in sorted(folder.glob("*.msg")):
                types.update(get_types_from_msg(path.read_text(encoding="utf-8"), f"wbt_msgs/msg/{path.stem}"))
            store.register(types)
            break
    return store


def _known(type_name: str) -> Typestore:
    store = typestore()
    if type_name not in store.fielddefs:
        raise UnknownMessageType(type_name)
    return store


def schema_text(type_name: str) -> str:
    """The ``ros2msg`` schema of ``type_name`` (e.g. ``std_msgs/msg/String``) with its dependencies."""
    return _known(type_name).generate_msgdef(type_name, ros_version=2)[0]


def type_hash(type_name: str) -> str:
    """``RIHS01_<sha256>`` of ``type_name``, as rosidl computes it at build time."""
    return _known(type_name).hash_rihs01(type_name)


def encoder(type_name: str) -> Callable[[Any], bytes]:
    """A function: message (an object with the type's fields, or a dict of them) -> CDR bytes."""
    store = _known(type_name)

    def encode(message: Any) -> bytes:
        return bytes(store.serialize_cdr(_as_message(store, type_name, message), type_name))

    return encode


def _as_message(store: Typestore, type_name: str, value: Any) -> Any:
    """``value`` as rosbags' message class of ``type_name`` (nested types, numpy arrays)."""
    fields = {}
    for name, (kind, desc) in store.fielddefs[type_name][1]:
        item = value[name] if isinstance(value, Mapping) else getattr(value, name)
        fields[name] = _as_field(store, kind, desc, item)
    return store.types[type_name](**fields)


def _as_field(store: Typestore, kind: Nodetype, desc: Any, value: Any) -> Any:
    if kind == Nodetype.NAME:
        return _as_message(store, desc, value)
    if kind == Nodetype.BASE:
        return value
    (inner_kind, inner_desc), _length = desc  # ARRAY or SEQUENCE of ...
    if inner_kind == Nodetype.BASE and inner_desc[0] in _NUMPY_TYPES:
        return np.asarray(value, dtype=_NUMPY_TYPES[inner_desc[0]])
    return [_as_field(store, inner_kind, inner_desc, v) for v in value]
