"""MCAP bag files: our writer (rosbags' rosbag2 writer + our MCAP storage) and reader mirror
each other and agree with the mcap library's own reader; rosbag2's schema layout; the type
definitions and hashes equal the installed interfaces'; bad files give one line naming file,
record and reason."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
pytest.importorskip("rosbags", reason="rosbags (optional group 'bags') is not installed")

from raw_mcap import ROBOT, write_raw_mcap
from wbt_ros.bags.bag_writer import BagFolderWriter, BagWriter
from wbt_ros.bags.mcap_io import BagError, read_bag
from wbt_ros.bags.message_types import schema_text, type_hash

STRING = "std_msgs/msg/String"
ARRAY = "std_msgs/msg/Float64MultiArray"


def write_small_bag(path: Path) -> Path:
    with BagWriter(path) as w:
        w.add_topic("/interaction/contributor", STRING)
        w.add_topic("/interaction/rider_report", ARRAY)
        w.add_topic("/wellbeing_trust/recommended_action", STRING, depth=1, transient_local=True)
        w.write("/interaction/contributor", {"data": "scooter"}, 2_000, 1_500, sequence=7)
        w.write("/interaction/rider_report", {"layout": {"dim": [], "data_offset": 0}, "data": [5.5, 0.0]}, 1_000)
        w.write("/wellbeing_trust/recommended_action", {"data": "yield"}, 3_000)
        w.add_metadata("note", {"k": "v"})
    return path


def test_written_bag_reads_back_in_log_time_order_with_times_and_values(tmp_path):
    bag = read_bag(write_small_bag(tmp_path / "a.mcap"))
    assert bag.profile == "ros2"
    assert [m.log_time for m in bag.messages] == [1_000, 2_000, 3_000]
    report, contributor, action = bag.messages
    assert list(report.value.data) == [5.5, 0.0] and report.type_name == ARRAY
    assert contributor.value.data == "scooter"
    assert (contributor.publish_time, contributor.sequence, contributor.index) == (1_500, 7, 0)
    assert action.value.data == "yield"
    assert bag.metadata["note"] == {"k": "v"}


def test_channels_follow_the_ros2_profile_rosbag2_reads(tmp_path):
    bag = read_bag(write_small_bag(tmp_path / "a.mcap"))
    for info in bag.topics.values():
        assert (info.message_encoding, info.schema_encoding) == ("cdr", "ros2msg")
        assert "reliability: reliable" in info.metadata["offered_qos_profiles"]
        assert info.metadata["topic_type_hash"] == type_hash(info.type_name)
    latched = bag.topics["/wellbeing_trust/recommended_action"].metadata["offered_qos_profiles"]
    volatile = bag.topics["/interaction/contributor"].metadata["offered_qos_profiles"]
    assert "durability: transient_local" in latched and "depth: 1\n" in latched
    assert "durability: volatile" in volatile


def test_the_mcap_librarys_own_reader_decodes_our_files(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = write_small_bag(tmp_path / "a.mcap")
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 3  # indexed, with a summary
        decoded = [
            (ch.topic, schema.name, msg.log_time, value.data)
            for schema, ch, msg, value in reader.iter_decoded_messages(log_time_order=True)
        ]
    assert decoded[1] == ("/interaction/contributor", STRING, 2_000, "scooter")
    assert list(decoded[0][3]) == [5.5, 0.0]


def installed_share(probe: str, what: str) -> Path:
    """This environment's ``share/`` of ROS interface packages; skips when ``probe`` is absent."""
    share = Path(sys.prefix) / "share"
    if not (share / probe).exists():
        pytest.skip(f"no ROS {what} under {share} to compare with")
    return share


#: The types our bags carry (inputs, outputs, diagnostics); their dependencies come with them.
ROOT_TYPES = (STRING, ARRAY, "diagnostic_msgs/msg/DiagnosticArray")
SEPARATOR = "\n" + "=" * 80 + "\n"


def _long(short: str) -> str:
    pkg, _, name = short.rpartition("/")
    return f"{pkg}/msg/{name}"


def known_types() -> list[tuple[str, str, str]]:
    """(type name, package, message name) of every type in our schemas, dependencies included."""
    sources = Path(__file__).resolve().parents[1] / "interfaces" / "wbt_msgs" / "msg"
    roots = [*ROOT_TYPES, *(f"wbt_msgs/msg/{p.stem}" for p in sorted(sources.glob("*.msg")))]
    names = set(roots)
    for root in roots:
        names.update(_long(part.split("\n", 1)[0][5:]) for part in schema_text(root).split(SEPARATOR)[1:])
    return [(type_name, *type_name.split("/")[::2]) for type_name in sorted(names)]


def _fields(text: str) -> list[tuple[str, str]]:
    """A .msg text's field and constant lines as (short type name, rest without spaces)."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            type_token, rest = line.split(None, 1)
            out.append((type_token.rsplit("/", 1)[-1], "".join(rest.split())))
    return out


def test_schema_text_has_rosbag2s_layout_and_the_installed_interface_files_fields():
    """rosbag2's layout (the type, then each dependency once after 80 '=' and 'MSG: pkg/Type');
    each part holds the fields and constants of the installed .msg file (rosbags' text drops the
    comments, which no reader needs)."""
    share = installed_share("std_msgs/msg/String.msg", "interface files")
    for type_name, pkg, name in known_types():
        installed = share / pkg / "msg" / f"{name}.msg"
        if pkg == "wbt_msgs" and not installed.exists():
            installed = Path(__file__).resolve().parents[1] / "interfaces" / "wbt_msgs" / "msg" / f"{name}.msg"
        assert _fields(schema_text(type_name).split(SEPARATOR)[0]) == _fields(installed.read_text()), type_name
    parts = schema_text(ARRAY).split(SEPARATOR)
    assert [p.split("\n", 1)[0] for p in parts[1:]] == [
        "MSG: std_msgs/MultiArrayLayout",
        "MSG: std_msgs/MultiArrayDimension",
    ]
    diag = schema_text("diagnostic_msgs/msg/DiagnosticArray")
    headers = [line for line in diag.splitlines() if line.startswith("MSG: ")]
    assert sorted(headers) == [
        "MSG: builtin_interfaces/Time",
        "MSG: diagnostic_msgs/DiagnosticStatus",
        "MSG: diagnostic_msgs/KeyValue",
        "MSG: std_msgs/Header",
    ]


def test_writer_refuses_an_existing_file_and_leaves_it_alone(tmp_path):
    target = tmp_path / "a.mcap"
    target.write_text("precious")
    with pytest.raises(FileExistsError):
        BagWriter(target)
    assert target.read_text() == "precious"


def test_a_writer_that_fails_midway_leaves_no_file_behind(tmp_path):
    target = tmp_path / "a.mcap"
    with pytest.raises(RuntimeError):
        with BagWriter(target) as w:
            w.add_topic("/x", STRING)
            w.write("/x", {"data": "a"}, 1)
            raise RuntimeError("crash while recording")
    assert list(tmp_path.iterdir()) == []


def test_writing_a_value_the_schema_cannot_encode_names_the_topic(tmp_path):
    with pytest.raises(BagError, match="topic '/x'"):
        with BagWriter(tmp_path / "a.mcap") as w:
            w.add_topic("/x", ARRAY)
            w.write("/x", {"layout": {"dim": [], "data_offset": 0}, "data": ["not", "floats"]}, 1)
    assert not (tmp_path / "a.mcap").exists()


@pytest.fixture(scope="module")
def good_bytes(tmp_path_factory) -> bytes:
    return write_small_bag(tmp_path_factory.mktemp("good") / "a.mcap").read_bytes()


@pytest.mark.parametrize("keep", [0.02, 0.3, 0.6, 0.95, 0.999])
def test_a_truncated_file_is_reported_as_truncated_with_its_record_offset(tmp_path, good_bytes, keep):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good_bytes[: max(9, int(len(good_bytes) * keep))])
    with pytest.raises(BagError) as err:
        read_bag(cut)
    line = str(err.value)
    assert "\n" not in line and line.startswith(str(cut))
    assert "truncated" in line and "at byte" in line


def test_a_flipped_byte_inside_the_data_fails_the_chunk_crc(tmp_path, good_bytes):
    data = bytearray(good_bytes)
    pos = good_bytes.index(b"scooter")  # inside the chunk that holds the messages
    data[pos] ^= 0x20
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(BagError, match=r"chunk .*at byte \d+.*crc"):
        read_bag(bad)


@pytest.mark.parametrize(
    "content, reason",
    [(b"", "not an MCAP file"), (b"hello world, not a bag", "not an MCAP"), (b"\x89MCAP0\r\n", "truncated")],
)
def test_non_mcap_and_empty_files_are_refused_in_one_line(tmp_path, content, reason):
    p = tmp_path / "x.mcap"
    p.write_bytes(content)
    with pytest.raises(BagError, match=reason):
        read_bag(p)


def one_string_message(path: Path, compression: str = "NONE", dangling: str = "") -> Path:
    """One String message, a metadata record after the chunk, and optionally a dangling
    reference: ``dangling`` is "schema" or "channel"."""
    return write_raw_mcap(
        path,
        {STRING: None},
        [("/x", 99 if dangling == "schema" else STRING)],
        [(199 if dangling == "channel" else 0, ROBOT)],
        compression,
        {"note": {"where": "outside the chunks"}},
    )


@pytest.mark.parametrize(
    "dangling, reason",
    [
        ("schema", r"record 1 in chunk at byte \d+: channel '/x' refers to unknown schema id 99"),
        ("channel", r"message 0 \(chunk at byte \d+\): message refers to unknown channel id 199"),
    ],
)
def test_dangling_schema_and_channel_references_are_named(tmp_path, dangling, reason):
    path = one_string_message(tmp_path / "d.mcap", dangling=dangling)
    with pytest.raises(BagError, match=reason) as info:
        read_bag(path)
    assert "\n" not in str(info.value) and str(info.value).startswith(str(path))


def test_a_file_without_a_header_record_is_refused(tmp_path):
    """Magic, a footer, magic: framed correctly, but not a bag."""
    import struct

    footer = struct.pack("<BQQQI", 0x02, 20, 0, 0, 0)  # opcode, length, summary start, offset start, crc
    path = tmp_path / "h.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + footer + b"\x89MCAP0\r\n")
    with pytest.raises(BagError, match="byte 8: no header record"):
        read_bag(path)


def test_a_flipped_byte_outside_the_chunks_fails_the_data_section_crc(tmp_path):
    """Where the writer keeps a data-section CRC (rosbag2, like our BagWriter, does not by default)."""
    data = bytearray(one_string_message(tmp_path / "a.mcap").read_bytes())
    pos = data.index(b"outside the chunks")  # the metadata record, after the chunk
    data[pos] ^= 0x20
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(BagError, match=r"record \d+ at byte \d+: corrupt \(crc validation failed in DataEnd"):
        read_bag(bad)


@pytest.mark.parametrize("compression", ["ZSTD", "LZ4"])
def test_a_damaged_compressed_chunk_is_named_not_a_decompressor_traceback(tmp_path, compression):
    good = one_string_message(tmp_path / "c.mcap", compression=compression)
    assert read_bag(good).messages[0].value.data == "robot"
    data = bytearray(good.read_bytes())
    start = data.index(b"\x06", 8 + 1 + 8 + 20)  # the chunk's opcode, after the header record
    for k in range(start + 60, start + 68):  # inside the compressed bytes
        data[k] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(BagError, match=r"chunk \(record \d+ at byte \d+\): corrupt") as info:
        read_bag(bad)
    assert "\n" not in str(info.value)


def test_damaged_magic_at_either_end_is_named_with_its_byte_offset(tmp_path, good_bytes):
    for name, data, reason in [
        ("head", b"\x89MCAP1" + good_bytes[6:], r"byte 0: not an MCAP file \(bad magic\)"),
        ("tail", good_bytes[:-8] + b"\x89MCAP1\r\n", f"byte {len(good_bytes) - 8}: bad closing magic after the footer"),
    ]:
        bad = tmp_path / f"{name}.mcap"
        bad.write_bytes(data)
        with pytest.raises(BagError, match=reason):
            read_bag(bad)


def test_missing_file_and_directory_are_named(tmp_path):
    with pytest.raises(BagError, match="no such file"):
        read_bag(tmp_path / "nope.mcap")
    with pytest.raises(BagError, match="not a rosbag2 bag folder"):
        read_bag(tmp_path)


def test_garbled_cdr_payload_names_the_message_and_topic(tmp_path):
    """A message whose bytes do not decode with its schema (written raw, CRC valid)."""
    p = tmp_path / "g.mcap"
    with BagWriter(p) as w:
        w.add_topic("/interaction/rider_report", ARRAY)
        w.write_raw("/interaction/rider_report", b"\x00\x01\x00\x00\xff\xff\xff\x7f", 5)
    with pytest.raises(BagError, match=r"message 0 .*'/interaction/rider_report'.*cannot decode"):
        read_bag(p)


def test_committed_bags_have_no_leftover_partial_files():
    from wbt_ros.paths import BAG_DIR

    assert not [n for n in os.listdir(BAG_DIR) if n.startswith(".")]


def test_files_carry_jazzys_rosbag2_record_with_the_serialized_metadata(tmp_path):
    """Jazzy's MCAP writer stores the bag metadata (version 9) in a 'rosbag2' record; its reader
    then takes the channels' offered_qos_profiles as version 9 (string enums)."""
    import yaml

    bag = read_bag(write_small_bag(tmp_path / "a.mcap"))
    assert set(bag.metadata["rosbag2"]) == {"serialized_metadata"}
    meta = yaml.safe_load(bag.metadata["rosbag2"]["serialized_metadata"])
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["a.mcap"] and meta["message_count"] == 3
    assert meta["starting_time"] == {"nanoseconds_since_epoch": 1_000} and meta["duration"] == {"nanoseconds": 2_000}
    by_topic = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert by_topic["/interaction/rider_report"]["message_count"] == 1
    assert by_topic["/interaction/rider_report"]["topic_metadata"]["type_description_hash"] == type_hash(ARRAY)
    qos = bag.topics["/interaction/contributor"].metadata["offered_qos_profiles"]
    (profile,) = yaml.safe_load(qos)
    assert {k: profile[k] for k in ("history", "reliability", "durability", "liveliness")} == {
        "history": "keep_last",
        "reliability": "reliable",
        "durability": "volatile",
        "liveliness": "automatic",
    }
    assert by_topic["/interaction/contributor"]["topic_metadata"]["offered_qos_profiles"] == [profile]


def test_type_hashes_equal_the_ones_the_installed_jazzy_interfaces_ship():
    """RIHS01 of every type in our schemas == rosidl's, from share/<pkg>/msg/<Type>.json."""
    import json

    share = installed_share("std_msgs/msg/String.json", "type description files")
    for type_name, pkg, name in known_types():
        if pkg == "wbt_msgs":
            continue  # ours: checked against its own build below
        shipped = json.loads((share / pkg / "msg" / f"{name}.json").read_text())
        (expected,) = [h["hash_string"] for h in shipped["type_hashes"] if h["type_name"] == type_name]
        assert type_hash(type_name) == expected, type_name


def test_type_hashes_of_our_wbt_msgs_equal_the_ones_rosidl_generated():
    """wbt_msgs, registered from interfaces/wbt_msgs (constants, fixed arrays, nested own types),
    against the hashes of the wbt_msgs build that bootstrap.py installed."""
    import json

    built = Path(sys.prefix) / "share" / "wbt_msgs" / "msg"
    sources = Path(__file__).resolve().parents[1] / "interfaces" / "wbt_msgs" / "msg"
    if not built.is_dir() or not sources.is_dir():
        pytest.skip("wbt_msgs is not built into this environment")
    names = sorted(f"wbt_msgs/msg/{p.stem}" for p in sources.glob("*.msg"))
    assert names
    for type_name in names:
        shipped = json.loads((built / f"{type_name.rsplit('/', 1)[1]}.json").read_text())
        (expected,) = [h["hash_string"] for h in shipped["type_hashes"] if h["type_name"] == type_name]
        assert type_hash(type_name) == expected, type_name


def write_small_folder(path: Path) -> Path:
    with BagFolderWriter(path, custom_data={"who": "test"}) as w:
        w.add_topic("/interaction/contributor", STRING)
        w.add_topic("/interaction/rider_report", ARRAY)
        w.write("/interaction/contributor", {"data": "scooter"}, 2_000)
        w.write("/interaction/rider_report", {"layout": {"dim": [], "data_offset": 0}, "data": [5.5, 0.0]}, 1_000)
        w.write("/interaction/contributor", {"data": "robot"}, 4_000)
    return path


def test_bag_folder_has_metadata_yaml_listing_its_mcap_file(tmp_path):
    import yaml

    folder = write_small_folder(tmp_path / "run1")
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["run1_0.mcap"] and meta["files"][0]["path"] == "run1_0.mcap"
    assert meta["message_count"] == 3 and meta["files"][0]["message_count"] == 3
    assert meta["duration"] == {"nanoseconds": 3_000} and meta["custom_data"] == {"who": "test"}
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {"/interaction/contributor": 2, "/interaction/rider_report": 1}
    inner = read_bag(folder / "run1_0.mcap")  # the file alone carries the same metadata
    assert yaml.safe_load(inner.metadata["rosbag2"]["serialized_metadata"]) == meta
    bag = read_bag(folder)
    assert [m.value.data if m.topic.endswith("contributor") else list(m.value.data) for m in bag.messages] == [
        [5.5, 0.0],
        "scooter",
        "robot",
    ]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


def test_bag_folder_writer_refuses_an_existing_target_and_leaves_nothing_on_error(tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileExistsError):
        BagFolderWriter(tmp_path / "taken")
    with pytest.raises(RuntimeError):
        with BagFolderWriter(tmp_path / "half") as w:
            w.add_topic("/interaction/contributor", STRING)
            raise RuntimeError("recorder crashed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


@pytest.mark.parametrize(
    "damage, reason",
    [
        ("remove_metadata", "no metadata.yaml: not a rosbag2 bag folder"),
        ("remove_file", "lists f_0.mcap, which does not exist"),
        ("wrong_count", r"says 4 message\(s\), the files hold 3"),
        ("not_yaml", "not valid YAML"),
        ("sqlite", "storage 'sqlite3' is not supported"),
    ],
)
def test_damaged_bag_folder_is_refused_in_one_line(tmp_path, damage, reason):
    folder = write_small_folder(tmp_path / "f")
    meta = folder / "metadata.yaml"
    if damage == "remove_metadata":
        meta.unlink()
    elif damage == "remove_file":
        (folder / "f_0.mcap").unlink()
    elif damage == "wrong_count":
        meta.write_text(meta.read_text().replace("\n  message_count: 3\n", "\n  message_count: 4\n", 1))
    elif damage == "not_yaml":
        meta.write_text("rosbag2_bagfile_information: [unclosed\n")
    else:
        meta.write_text(meta.read_text().replace("storage_identifier: mcap", "storage_identifier: sqlite3"))
    with pytest.raises(BagError, match=reason) as info:
        read_bag(folder)
    assert "\n" not in str(info.value)


def test_without_the_mcap_libraries_reading_says_what_to_install_in_one_line(tmp_path):
    """A light install (no 'bags' extra): the module still loads, and reading names the extra."""
    import subprocess

    probe = (
        "import sys; sys.modules['mcap'] = None\n"
        "from wbt_ros.bags.mcap_io import BagError, read_bag\n"
        f"try:\n    read_bag({str(tmp_path / 'a.mcap')!r})\n"
        "except BagError as exc:\n    print(exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.count("\n") == 1 and "the MCAP libraries are not installed" in out and "wbt_ros[bags]" in out


def test_the_encoders_cdr_is_what_rclpy_reads_as_the_same_message():
    """rclpy reads the bag's bytes as the message a live publisher would send, of the same size.

    (Not byte-equal: Fast-CDR leaves its alignment padding uninitialised, rosbags writes zeros.)
    """
    pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from wbt_ros.bags.message_types import encoder

    msg = Float64MultiArray(data=[0.25, 6.5])
    msg.layout.dim = [MultiArrayDimension(label="report", size=2, stride=2)]
    as_dict = {"layout": {"dim": [{"label": "report", "size": 2, "stride": 2}], "data_offset": 0}, "data": [0.25, 6.5]}
    ours = encoder(ARRAY)(as_dict)
    assert deserialize_message(ours, Float64MultiArray) == msg
    assert len(ours) == len(serialize_message(msg))
    assert encoder(ARRAY)(msg) == ours  # an rclpy message object encodes the same as its dict


def test_reading_a_bag_and_the_nodes_modules_do_not_import_rosbags():
    """rosbags is the writer's: replay, live replay and the node run without it."""
    import subprocess

    from wbt_ros.paths import BAG_DIR

    probe = (
        "import sys\n"
        "import wbt_ros.bags.replay as r, wbt_ros.node.decision_node, wbt_ros.node.remote\n"
        f"r.read_input_bag({str(BAG_DIR / 'demo')!r})\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rosbags'))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_without_rosbags_writing_says_what_to_install_in_one_line(tmp_path):
    """rosbags (the 'bags' extra) missing: the writer module still loads, writing names the extra."""
    import subprocess

    probe = (
        "import sys; sys.modules['rosbags'] = None\n"
        "from wbt_ros.bags.bag_writer import BagFolderWriter\n"
        "from wbt_ros.bags.mcap_io import BagError\n"
        f"try:\n    BagFolderWriter({str(tmp_path / 'b')!r})\n"
        "except BagError as exc:\n    print(exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.count("\n") == 1 and "not installed" in out and "wbt_ros[bags]" in out
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["late.mcap", "late_folder"])
def test_a_target_that_appears_while_writing_is_left_alone_and_the_bag_kept_aside(tmp_path, name):
    target = tmp_path / name
    writer = BagWriter(target) if name.endswith(".mcap") else BagFolderWriter(target)
    writer.add_topic("/x", STRING)
    writer.write("/x", {"data": "a"}, 1)
    target.write_text("someone else's")
    with pytest.raises(FileExistsError, match="appeared while recording; the bag is left in"):
        writer.close()
    assert target.read_text() == "someone else's"
    (left,) = [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert len(read_bag(next(left.rglob("*.mcap"))).messages) == 1
