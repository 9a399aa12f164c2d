"""Private APIs of other projects that wbt_ros relies on, pinned so a change fails here, loudly,
with the place to fix, instead of somewhere downstream (or silently).

* rclpy ``Node._parameter_overrides`` (read by :mod:`wbt_ros.node.parameter_overrides`): the
  values given at start-up; rclpy has no public accessor.  Bounded by the ``ros`` extra (<8).
* ``rosbags.rosbag2.Writer``'s storage-plugin interface (used by :mod:`wbt_ros.bags.bag_writer`
  with our :class:`~wbt_ros.bags.mcap_storage.McapStorage` set as its ``storage``): the calls
  it makes on a plugin (``add_msgtype``, ``add_connection``, ``write``, ``close(version,
  metadata)``) are typed but not documented.  Bounded by the ``bags`` extra (<0.12).
* ``rclpy.experimental.EventsExecutor`` (the node's default executor): public but marked
  experimental, so its presence and base class are pinned too.
"""

from __future__ import annotations

import sys
from importlib.metadata import version
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


def _changed(what: str, where: str, exc: BaseException | None = None) -> str:
    detail = f" ({exc.__class__.__name__}: {exc})" if exc is not None else ""
    return (
        f"{what} changed{detail}. {where} relies on it: adapt that code to the new version, or keep the "
        "version bound in pyproject.toml below this version."
    )


# -- rclpy ---------------------------------------------------------------------------------------


@pytest.mark.ros
def test_rclpy_node_keeps_the_start_up_parameter_values_in_parameter_overrides():
    pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from wbt_ros.node.parameter_overrides import PRIVATE_ATTRIBUTE, parameter_overrides

    where = "wbt_ros/node/parameter_overrides.py (unknown-parameter warnings, quoted values in errors)"
    what = f"rclpy {version('rclpy')}: Node.{PRIVATE_ATTRIBUTE}"
    context = Context()
    rclpy.init(context=context, args=["--ros-args", "-p", "wbt_probe_from_cli:=7"])
    try:
        node = rclpy.create_node(
            "wbt_private_api_probe",
            context=context,
            start_parameter_services=False,
            parameter_overrides=[Parameter("wbt_probe_given", value="x")],
        )
        try:
            overrides = parameter_overrides(node)
            assert overrides is not None, _changed(f"{what} (missing or not a dict)", where)
            try:
                from_cli, given = overrides["wbt_probe_from_cli"], overrides["wbt_probe_given"]
                values = (from_cli.value, given.value)
            except (KeyError, AttributeError) as exc:
                pytest.fail(_changed(f"{what} (content: {overrides!r})", where, exc))
            assert values == (7, "x"), _changed(f"{what} (values {values!r})", where)
            # declared parameters do not leave it, so 'given but not declared' stays computable
            node.declare_parameter("wbt_probe_given", "default")
            assert "wbt_probe_given" in parameter_overrides(node), _changed(what, where)
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.ros
def test_rclpy_experimental_events_executor_runs_a_node_like_an_executor():
    pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
    import rclpy
    from rclpy.context import Context

    where = "wbt_ros/node/__init__.py and the node's 'executor' parameter (default 'events')"
    what = f"rclpy {version('rclpy')}: rclpy.experimental.EventsExecutor"
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError as exc:
        pytest.fail(_changed(what, where, exc))
    context = Context()
    rclpy.init(context=context)
    try:
        executor = EventsExecutor(context=context)  # a factory function in rclpy 7.1
        missing = [m for m in ("add_node", "spin_once", "shutdown") if not callable(getattr(executor, m, None))]
        assert not missing, _changed(f"{what} (no {', '.join(missing)})", where)
        node = rclpy.create_node("wbt_events_executor_probe", context=context, start_parameter_services=False)
        fired = []
        node.create_timer(0.01, lambda: fired.append(1))
        executor.add_node(node)
        for _ in range(500):
            executor.spin_once(timeout_sec=0.05)
            if fired:
                break
        assert fired, _changed(f"{what} (a timer never fired)", where)
        executor.shutdown()
        node.destroy_node()
    finally:
        context.try_shutdown()


# -- rosbags --------------------------------------------------------------------------------------


@pytest.mark.bags
def test_rosbags_writer_drives_our_storage_plugin(tmp_path):
    """rosbags' Writer calls our plugin as bag_writer expects and writes metadata.yaml itself."""
    pytest.importorskip("rosbags", reason="rosbags (optional group 'bags') is not installed")
    pytest.importorskip("mcap", reason="the MCAP libraries (optional group 'bags') are not installed")
    import yaml

    from wbt_ros.bags.bag_writer import BagFolderWriter
    from wbt_ros.bags.mcap_io import read_bag

    what = f"rosbags {version('rosbags')}: rosbag2.Writer's storage plugin calls"
    where = "wbt_ros/bags/bag_writer.py (_AtomicBag) and wbt_ros/bags/mcap_storage.py"
    try:
        with BagFolderWriter(tmp_path / "b") as w:
            w.add_topic("/t", "std_msgs/msg/String")
            w.write("/t", {"data": "x"}, 5, publish_time=4, sequence=2)
        meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        (message,) = read_bag(tmp_path / "b").messages
    except Exception as exc:  # noqa: BLE001 -- any change of the interface lands here
        pytest.fail(_changed(what, where, exc))
    assert meta["relative_file_paths"] == ["b_0.mcap"] and meta["message_count"] == 1, _changed(what, where)
    assert (message.value.data, message.log_time, message.publish_time, message.sequence) == ("x", 5, 4, 2), _changed(
        what, where
    )


@pytest.mark.ros
def test_without_the_private_attribute_the_node_helper_degrades_to_no_values():
    """If rclpy drops it anyway, the node starts (no unknown-parameter check) rather than failing."""
    pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
    import rclpy
    from rclpy.context import Context

    from wbt_ros.node.parameter_overrides import PRIVATE_ATTRIBUTE, given_parameters, parameter_overrides

    context = Context()
    rclpy.init(context=context, args=["--ros-args", "-p", "wbt_probe:=1"])
    try:
        node = rclpy.create_node("wbt_private_api_gone", context=context, start_parameter_services=False)
        try:
            assert set(given_parameters(node)) == {"wbt_probe"}
            delattr(node, PRIVATE_ATTRIBUTE)
            assert parameter_overrides(node) is None
            assert given_parameters(node) == {} and node._wbt_warned_overrides  # warned once
            assert given_parameters(node) == {}
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()
