"""ROS 2 type description hashes (``RIHS01_<sha256>``, REP 2011) computed from ``.msg`` text.

Jazzy's rosbag2 stores one per topic (``topic_type_hash`` in the MCAP channel metadata,
``type_description_hash`` in ``metadata.yaml``); ``ros2 bag play`` and Foxglove use it to tell
two versions of a type with the same name apart.  The hash is what ``rosidl`` computes at
build time: the type description (the type's fields and those of every type it refers to,
without default values or constants) as compact JSON, SHA-256.  We compute it from the
interface texts in :mod:`.ros2msg` (no ROS packages needed), and the tests check the result
against the hashes the installed Jazzy interface packages ship (``share/<pkg>/msg/<T>.json``).
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping

from .ros2msg import MESSAGE_DEFINITIONS, UnknownMessageType

PREFIX = "RIHS01_"

# type_description_interfaces/msg/FieldType: scalar ids; +48 fixed array, +96 bounded
# sequence, +144 unbounded sequence.
_SCALAR_IDS = {
    "nested": 1,
    "int8": 2,
    "uint8": 3,
    "int16": 4,
    "uint16": 5,
    "int32": 6,
    "uint32": 7,
    "int64": 8,
    "uint64": 9,
    "float32": 10,
    "float64": 11,
    "char": 3,  # msg 'char' is uint8 in IDL
    "bool": 15,
    "byte": 16,
    "string": 17,
    "wstring": 18,
}
_BOUNDED_STRING = {"string": 21, "wstring": 22}
_ARRAY, _BOUNDED_SEQUENCE, _SEQUENCE = 48, 96, 144
_FIELD = re.compile(r"^\s*([A-Za-z0-9_/]+)((?:<=\d+)?)(\[(?:<=)?\d*\])?\s+([A-Za-z0-9_]+)\s*(.*)$")


def _fields(type_name: str, definitions: Mapping[str, str]) -> list[dict]:
    """The field list of the type description (constants skipped: they are not hashed)."""
    package = type_name.split("/", 1)[0]
    fields = []
    for line in definitions[type_name].splitlines():
        line = line.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        match = _FIELD.match(line)
        if match is None:
            raise ValueError(f"{type_name}: cannot parse field line {line!r}")
        base, string_bound, array, name, rest = match.groups()
        if rest.startswith("="):  # a constant, e.g. 'byte OK=0'
            continue
        if "=" in name:
            continue
        nested = ""
        if base in _SCALAR_IDS and base != "nested":
            type_id = _SCALAR_IDS[base]
        else:
            type_id = _SCALAR_IDS["nested"]
            pkg, _, short = base.rpartition("/")
            nested = f"{pkg or package}/msg/{short}"
        string_capacity = 0
        if string_bound:
            type_id = _BOUNDED_STRING[base]
            string_capacity = int(string_bound[2:])
        capacity = 0
        if array is not None:
            inner = array[1:-1]
            if inner == "":
                type_id += _SEQUENCE
            elif inner.startswith("<="):
                type_id += _BOUNDED_SEQUENCE
                capacity = int(inner[2:])
            else:
                type_id += _ARRAY
                capacity = int(inner)
        fields.append(
            {
                "name": name,
                "type": {
                    "type_id": type_id,
                    "capacity": capacity,
                    "string_capacity": string_capacity,
                    "nested_type_name": nested,
                },
            }
        )
    return fields


def type_description(type_name: str, definitions: Mapping[str, str] | None = None) -> dict:
    """``type_description_interfaces/msg/TypeDescription`` as a dict, without default values.

    ``definitions``: type name -> ``.msg`` text (default: the types :mod:`.ros2msg` knows)."""
    definitions = MESSAGE_DEFINITIONS if definitions is None else definitions
    if type_name not in definitions:
        raise UnknownMessageType(type_name)
    referenced: dict[str, list[dict]] = {}
    pending = [type_name]
    while pending:
        name = pending.pop()
        for field in _fields(name, definitions):
            nested = field["type"]["nested_type_name"]
            if nested and nested not in referenced and nested != type_name:
                if nested not in definitions:
                    raise UnknownMessageType(nested)
                referenced[nested] = _fields(nested, definitions)
                pending.append(nested)
    return {
        "type_description": {"type_name": type_name, "fields": _fields(type_name, definitions)},
        "referenced_type_descriptions": [
            {"type_name": name, "fields": referenced[name]} for name in sorted(referenced)
        ],
    }


def type_hash(type_name: str, definitions: Mapping[str, str] | None = None) -> str:
    """``RIHS01_...`` for ``type_name`` (e.g. ``std_msgs/msg/String``), as rosidl computes it."""
    text = json.dumps(
        type_description(type_name, definitions),
        ensure_ascii=True,
        allow_nan=False,
        indent=None,
        separators=(", ", ": "),
        sort_keys=False,
    )
    return PREFIX + hashlib.sha256(text.encode("utf-8")).hexdigest()
