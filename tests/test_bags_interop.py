"""Our bags as other tools read them (rosbag2 and Foxglove Studio cannot run here): the
``rosbags`` library opens every committed bag folder and decodes every message; Foxglove's
own JavaScript libraries decode every message of every committed MCAP file (skipped, with the
reason, without node/npm); our MCAP storage gives the metadata rosbags' own MCAP plugin gives.
``wbt record`` outputs are checked the same way in tests/test_bags_live.py and tests/test_bags_record.py."""

from __future__ import annotations

import pytest
import yaml

pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
pytest.importorskip("rosbags", reason="rosbags (optional group 'bags') is not installed")

from bag_readers import _same, assert_rosbags_reads_like_us, foxglove_read, plain
from wbt_ros.bags.bag_writer import BagFolderWriter, qos_profile
from wbt_ros.bags.mcap_io import read_bag
from wbt_ros.bags.message_types import type_hash
from wbt_ros.paths import BAG_DIR

# scenario bags; recorded/ (recordings of the node) is read in tests/test_bags_node_outputs.py
FOLDERS = sorted(p for p in BAG_DIR.iterdir() if p.is_dir() and not p.name.startswith(".") and p.name != "recorded")


@pytest.mark.parametrize("folder", FOLDERS, ids=[p.name for p in FOLDERS])
def test_rosbags_opens_each_committed_bag_folder_and_decodes_every_message(folder):
    assert assert_rosbags_reads_like_us(folder) == len(read_bag(folder).messages) > 0


def test_every_scenario_is_a_committed_bag_folder_and_rosbags_decodes_all_their_messages():
    from wbt_ros.bags.scenarios import all_scenarios

    assert sorted(f.name for f in FOLDERS) == sorted(sc.filename for sc in all_scenarios())
    total = sum(len(read_bag(f).messages) for f in FOLDERS)
    assert sum(assert_rosbags_reads_like_us(f) for f in FOLDERS) == total >= 493  # 493: the 39 std_msgs bags


def _keys(node, prefix=""):
    """Every key path of a nested mapping (lists: their first element)."""
    if isinstance(node, dict):
        return {k for key, value in node.items() for k in {prefix + key} | _keys(value, prefix + key + ".")}
    if isinstance(node, list) and node:
        return _keys(node[0], prefix)
    return set()


def test_our_mcap_storage_gives_the_metadata_rosbags_own_mcap_plugin_gives(tmp_path):
    """The same bag through rosbags' writer with its own MCAP plugin and with ours: the same
    metadata.yaml but for the storage file's name (rosbag2's ``NAME_0.mcap``) and the ROS
    distribution (rosbags writes its own name, ``rosbags``; we write ``jazzy`` as rosbag2 does)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / "theirs", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(
            "/interaction/contributor", "std_msgs/msg/String", typestore=store, offered_qos_profiles=[qos_profile()]
        )
        writer.write(
            conn, 5, store.serialize_cdr(store.types["std_msgs/msg/String"](data="robot"), "std_msgs/msg/String")
        )
    with BagFolderWriter(tmp_path / "ours") as ours:
        ours.add_topic("/interaction/contributor", "std_msgs/msg/String")
        ours.write("/interaction/contributor", {"data": "robot"}, 5)
    theirs_meta = yaml.safe_load((tmp_path / "theirs" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    ours_meta = yaml.safe_load((tmp_path / "ours" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert _keys(theirs_meta) == _keys(ours_meta) and ours_meta["version"] == 9
    assert ours_meta["relative_file_paths"] == ["ours_0.mcap"] and theirs_meta["relative_file_paths"] == ["theirs.mcap"]
    assert (theirs_meta["ros_distro"], ours_meta["ros_distro"]) == ("rosbags", "jazzy")
    for meta in (theirs_meta, ours_meta):
        meta.pop("relative_file_paths")
        meta.pop("ros_distro")
        meta["files"][0].pop("path")
    assert ours_meta == theirs_meta
    topic = ours_meta["topics_with_message_count"][0]["topic_metadata"]
    assert topic["type_description_hash"] == store.hash_rihs01("std_msgs/msg/String")


def test_foxglove_libraries_decode_every_message_of_every_committed_bag():
    files = [f / f"{f.name}_0.mcap" for f in FOLDERS]
    decoded = foxglove_read(files)
    total = 0
    for folder, path in zip(FOLDERS, files):
        theirs = decoded[str(path.resolve())]
        ours = read_bag(path)
        assert theirs["profile"] == "ros2"
        assert len(theirs["messages"]) == len(ours.messages) > 0
        for (topic, log_time, value), mine in zip(sorted(theirs["messages"], key=lambda m: int(m[1])), ours.messages):
            assert (topic, int(log_time)) == (mine.topic, mine.log_time)
            assert _same(value, plain(mine.value)), (path, topic, value)
        for topic, metadata in theirs["channels"].items():
            assert metadata["topic_type_hash"] == type_hash(ours.topics[topic].type_name)
            assert yaml.safe_load(metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
        meta = yaml.safe_load(theirs["metadata"]["rosbag2"]["serialized_metadata"])
        assert meta == yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        total += len(theirs["messages"])
    assert total == sum(len(read_bag(f).messages) for f in FOLDERS) >= 493
