"""ros2msg schemas exactly as rosbag2 writes them, and the QoS metadata it stores per topic.

An MCAP schema record of encoding ``ros2msg`` holds the root type's ``.msg`` text followed by
every dependency's text, each introduced by a line of 80 ``=`` and a ``MSG: pkg/Type`` line
(rosbag2's ``LocalMessageDefinitionSource``: dependencies depth-first, each once, in sorted
order per level, named as the field type names them).  The texts below are the ROS 2 Jazzy
interface files verbatim, so our bags carry the same schema bytes as ``ros2 bag record``
would, and ``ros2 bag play`` / Foxglove decode them without the packages installed.

Message *content* is not interpreted here (that is ``msg_adapters``'s job); this module only
describes the file format.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from ..paths import REPO_ROOT

#: ROS 2 type name -> the interface file's text (Jazzy).
MESSAGE_DEFINITIONS: dict[str, str] = {
    "std_msgs/msg/String": (
        "# This was originally provided as an example message.\n"
        "# It is deprecated as of Foxy\n"
        "# It is recommended to create your own semantically meaningful message.\n"
        "# However if you would like to continue using this please use the equivalent in example_msgs.\n"
        "\n"
        "string data\n"
    ),
    "std_msgs/msg/Float64MultiArray": (
        "# This was originally provided as an example message.\n"
        "# It is deprecated as of Foxy\n"
        "# It is recommended to create your own semantically meaningful message.\n"
        "# However if you would like to continue using this please use the equivalent in example_msgs.\n"
        "\n"
        "# Please look at the MultiArrayLayout message definition for\n"
        "# documentation on all multiarrays.\n"
        "\n"
        "MultiArrayLayout  layout        # specification of data layout\n"
        "float64[]         data          # array of data\n"
    ),
    "std_msgs/msg/MultiArrayLayout": (
        "# This was originally provided as an example message.\n"
        "# It is deprecated as of Foxy\n"
        "# It is recommended to create your own semantically meaningful message.\n"
        "# However if you would like to continue using this please use the equivalent in example_msgs.\n"
        "\n"
        "# The multiarray declares a generic multi-dimensional array of a\n"
        "# particular data type.  Dimensions are ordered from outer most\n"
        "# to inner most.\n"
        "#\n"
        "# Accessors should ALWAYS be written in terms of dimension stride\n"
        "# and specified outer-most dimension first.\n"
        "#\n"
        "# multiarray(i,j,k) = data[data_offset + dim_stride[1]*i + dim_stride[2]*j + k]\n"
        "#\n"
        "# A standard, 3-channel 640x480 image with interleaved color channels\n"
        "# would be specified as:\n"
        "#\n"
        '# dim[0].label  = "height"\n'
        "# dim[0].size   = 480\n"
        "# dim[0].stride = 3*640*480 = 921600  (note dim[0] stride is just size of image)\n"
        '# dim[1].label  = "width"\n'
        "# dim[1].size   = 640\n"
        "# dim[1].stride = 3*640 = 1920\n"
        '# dim[2].label  = "channel"\n'
        "# dim[2].size   = 3\n"
        "# dim[2].stride = 3\n"
        "#\n"
        "# multiarray(i,j,k) refers to the ith row, jth column, and kth channel.\n"
        "\n"
        "MultiArrayDimension[] dim # Array of dimension properties\n"
        "uint32 data_offset        # padding bytes at front of data\n"
    ),
    "std_msgs/msg/MultiArrayDimension": (
        "# This was originally provided as an example message.\n"
        "# It is deprecated as of Foxy\n"
        "# It is recommended to create your own semantically meaningful message.\n"
        "# However if you would like to continue using this please use the equivalent in example_msgs.\n"
        "\n"
        "string label   # label of given dimension\n"
        "uint32 size    # size of given dimension (in type units)\n"
        "uint32 stride  # stride of given dimension\n"
    ),
    "std_msgs/msg/Header": (
        "# Standard metadata for higher-level stamped data types.\n"
        "# This is generally used to communicate timestamped data\n"
        "# in a particular coordinate frame.\n"
        "\n"
        "# Two-integer timestamp that is expressed as seconds and nanoseconds.\n"
        "builtin_interfaces/Time stamp\n"
        "\n"
        "# Transform frame with which this data is associated.\n"
        "string frame_id\n"
    ),
    "builtin_interfaces/msg/Time": (
        "# This message communicates ROS Time defined here:\n"
        "# https://design.ros2.org/articles/clock_and_time.html\n"
        "\n"
        "# The seconds component, valid over all int32 values.\n"
        "int32 sec\n"
        "\n"
        "# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component. \n"
        "# e.g.\n"
        "# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}\n"
        "# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}\n"
        "uint32 nanosec\n"
    ),
    "diagnostic_msgs/msg/DiagnosticArray": (
        "# This message is used to send diagnostic information about the state of the robot.\n"
        "std_msgs/Header header # for timestamp\n"
        "DiagnosticStatus[] status # an array of components being reported on\n"
    ),
    "diagnostic_msgs/msg/DiagnosticStatus": (
        "# This message holds the status of an individual component of the robot.\n"
        "\n"
        "# Possible levels of operations.\n"
        "byte OK=0\n"
        "byte WARN=1\n"
        "byte ERROR=2\n"
        "byte STALE=3\n"
        "\n"
        "# Level of operation enumerated above.\n"
        "byte level\n"
        "# A description of the test/component reporting.\n"
        "string name\n"
        "# A description of the status.\n"
        "string message\n"
        "# A hardware unique string.\n"
        "string hardware_id\n"
        "# An array of values associated with the status.\n"
        "KeyValue[] values\n"
        "\n"
    ),
    "diagnostic_msgs/msg/KeyValue": (
        "# What to label this value when viewing.\nstring key\n# A value to track over time.\nstring value\n"
    ),
}


def _interface_dirs() -> list:
    """Where the wbt_msgs .msg files are: the repository (the source) or an install prefix."""
    return [REPO_ROOT / "interfaces" / "wbt_msgs" / "msg", Path(sys.prefix) / "share" / "wbt_msgs" / "msg"]


def _load_wbt_msgs() -> None:
    """Add our own interface files verbatim (they are the schema text rosbag2 would store)."""
    for folder in _interface_dirs():
        if folder.is_dir():
            for path in sorted(folder.glob("*.msg")):
                MESSAGE_DEFINITIONS.setdefault(f"wbt_msgs/msg/{path.stem}", path.read_text(encoding="utf-8"))
            return


_load_wbt_msgs()

_PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}
# rosbag2's MSG_FIELD_TYPE_REGEX: the type token at the start of a line ("pkg/Type[] name").
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_DELIMITER = "=" * 80 + "\n"


class UnknownMessageType(KeyError):
    """A type this module has no definition for."""


def _long_name(short: str) -> str:
    """``std_msgs/MultiArrayLayout`` -> ``std_msgs/msg/MultiArrayLayout``."""
    pkg, _, name = short.rpartition("/")
    return short if "/msg/" in short else f"{pkg.split('/')[0]}/msg/{name}"


def _dependencies(type_name: str) -> list[str]:
    """Field types of ``type_name`` that are messages, as written (``pkg/Type``), sorted."""
    package = type_name.split("/", 1)[0]
    deps = set()
    for match in _FIELD_TYPE.finditer(MESSAGE_DEFINITIONS[type_name]):
        token = match.group(1)
        if token in _PRIMITIVES:
            continue
        deps.add(token if "/" in token else f"{package}/{token}")
    return sorted(deps)


def full_definition(type_name: str) -> str:
    """The schema text rosbag2 stores for ``type_name`` (e.g. ``std_msgs/msg/String``)."""
    if type_name not in MESSAGE_DEFINITIONS:
        raise UnknownMessageType(type_name)
    seen: set[str] = set()

    def append(name: str) -> str:
        text = MESSAGE_DEFINITIONS[name]
        for dep in _dependencies(name):
            if dep in seen:
                continue
            seen.add(dep)
            long = _long_name(dep)
            if long not in MESSAGE_DEFINITIONS:
                raise UnknownMessageType(long)
            text += "\n" + _DELIMITER + "MSG: " + dep + "\n" + append(long)
        return text

    return append(type_name)


#: RMW_DURATION_INFINITE as rosbag2 writes it (what a publisher with default QoS offers).
INFINITE = {"sec": 9223372036, "nsec": 854775807}


def qos_profile(depth: int = 10, transient_local: bool = False) -> dict:
    """One offered QoS profile as rosbag2's metadata version 9 holds it (string enums)."""
    return {
        "history": "keep_last",
        "depth": int(depth),
        "reliability": "reliable",
        "durability": "transient_local" if transient_local else "volatile",
        "deadline": dict(INFINITE),
        "lifespan": dict(INFINITE),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


def offered_qos_profiles(depth: int = 10, transient_local: bool = False) -> str:
    """``offered_qos_profiles`` channel metadata: one reliable KEEP_LAST publisher, as the YAML
    text Jazzy's rosbag2 stores (metadata version 9: string enums, block style).

    Our files carry the ``rosbag2`` record with ``serialized_metadata`` (version 9), so
    rosbag2's MCAP reader decodes this as version 9, and ``ros2 bag play`` offers the same
    QoS (transient local for a latched topic such as ``recommended_action``)."""
    p = qos_profile(depth, transient_local)

    def duration(key):
        return f"  {key}:\n    sec: {p[key]['sec']}\n    nsec: {p[key]['nsec']}\n"

    return (
        f"- history: {p['history']}\n  depth: {p['depth']}\n  reliability: {p['reliability']}\n"
        f"  durability: {p['durability']}\n"
        + duration("deadline")
        + duration("lifespan")
        + f"  liveliness: {p['liveliness']}\n"
        + duration("liveliness_lease_duration")
        + "  avoid_ros_namespace_conventions: false"
    )
