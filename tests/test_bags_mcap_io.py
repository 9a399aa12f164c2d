"""MCAP bag files: our writer and reader mirror each other and agree with the mcap libraries'
own reader; rosbag2's schema text; bad files give one line naming file, record and reason."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")

from wbt_ros.bags.mcap_io import BagError, BagWriter, read_bag
from wbt_ros.bags.ros2msg import MESSAGE_DEFINITIONS, full_definition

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
        assert "reliability: 1" in info.metadata["offered_qos_profiles"]
    latched = bag.topics["/wellbeing_trust/recommended_action"].metadata["offered_qos_profiles"]
    volatile = bag.topics["/interaction/contributor"].metadata["offered_qos_profiles"]
    assert "durability: 1" in latched and "depth: 1\n" in latched  # transient local
    assert "durability: 2" in volatile


def test_the_mcap_librarys_own_reader_decodes_our_files(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = write_small_bag(tmp_path / "a.mcap")
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 3  # indexed, with a summary
        decoded = [(ch.topic, schema.name, msg.log_time, value.data)
                   for schema, ch, msg, value in reader.iter_decoded_messages(log_time_order=True)]
    assert decoded[1] == ("/interaction/contributor", STRING, 2_000, "scooter")
    assert list(decoded[0][3]) == [5.5, 0.0]


def test_schema_text_is_rosbag2s_concatenation_of_the_installed_interface_files():
    share = Path(sys.prefix) / "share"
    if not (share / "std_msgs" / "msg" / "String.msg").exists():
        pytest.skip(f"no ROS interface files under {share} to compare with")
    for type_name in MESSAGE_DEFINITIONS:
        pkg, _, name = type_name.split("/")
        assert MESSAGE_DEFINITIONS[type_name] == (share / pkg / "msg" / f"{name}.msg").read_text(), type_name
    text = full_definition(ARRAY)
    sep = "\n" + "=" * 80 + "\n"
    parts = text.split(sep)
    assert parts[0] == (share / "std_msgs/msg/Float64MultiArray.msg").read_text()
    assert parts[1] == "MSG: std_msgs/MultiArrayLayout\n" + (share / "std_msgs/msg/MultiArrayLayout.msg").read_text()
    assert parts[2] == "MSG: std_msgs/MultiArrayDimension\n" + \
        (share / "std_msgs/msg/MultiArrayDimension.msg").read_text()
    diag = full_definition("diagnostic_msgs/msg/DiagnosticArray")
    headers = [line for line in diag.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: diagnostic_msgs/DiagnosticStatus", "MSG: diagnostic_msgs/KeyValue",
                       "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]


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


@pytest.mark.parametrize("content, reason", [(b"", "not an MCAP file"), (b"hello world, not a bag", "not an MCAP"),
                                             (b"\x89MCAP0\r\n", "truncated")])
def test_non_mcap_and_empty_files_are_refused_in_one_line(tmp_path, content, reason):
    p = tmp_path / "x.mcap"
    p.write_bytes(content)
    with pytest.raises(BagError, match=reason):
        read_bag(p)


def test_missing_file_and_directory_are_named(tmp_path):
    with pytest.raises(BagError, match="no such file"):
        read_bag(tmp_path / "nope.mcap")
    with pytest.raises(BagError, match="is a directory"):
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


def test_files_carry_the_rosbag2_record_that_fixes_the_qos_metadata_version(tmp_path):
    """rosbag2 reads integer QoS enums (version 8) when the 'rosbag2' record has no
    serialized_metadata; without any record Jazzy would expect string enums."""
    bag = read_bag(write_small_bag(tmp_path / "a.mcap"))
    assert bag.metadata["rosbag2"] == {"ROS_DISTRO": "jazzy"}
    qos = bag.topics["/interaction/contributor"].metadata["offered_qos_profiles"]
    import yaml

    (profile,) = yaml.safe_load(qos)
    assert {k: profile[k] for k in ("history", "reliability", "durability", "liveliness")} == \
        {"history": 1, "reliability": 1, "durability": 2, "liveliness": 1}
