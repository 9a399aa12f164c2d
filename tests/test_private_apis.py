"""Private APIs of other projects that wbt_ros relies on, pinned so a change fails here, loudly,
with the place to fix, instead of somewhere downstream (or silently).

* rclpy ``Node._parameter_overrides`` (read by :mod:`wbt_ros.node.parameter_overrides`): the
  values given at start-up; rclpy has no public accessor.  Bounded by the ``ros`` extra (<8).
* ``mcap_ros2._dynamic.serialize_dynamic`` (used by :class:`wbt_ros.bags.mcap_io.BagWriter`):
  the CDR encoder behind mcap_ros2's public ``Writer``, which cannot attach the
  ``offered_qos_profiles`` channel metadata rosbag2 needs.  Bounded by the ``bags`` extra (<0.7).
* ``rclpy.experimental.EventsExecutor`` (the node's default executor): public but marked
  experimental, so its presence and base class are pinned too.
"""

from __future__ import annotations

import io
import struct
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


# -- mcap_ros2 -----------------------------------------------------------------------------------

CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: plain CDR, little endian


def _serializer(type_name: str):
    pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
    from wbt_ros.bags.ros2msg import full_definition

    what = f"mcap-ros2-support {version('mcap-ros2-support')}: mcap_ros2._dynamic.serialize_dynamic"
    where = "wbt_ros/bags/mcap_io.py (BagWriter._encoder)"
    try:
        from mcap_ros2._dynamic import serialize_dynamic

        return serialize_dynamic(type_name, full_definition(type_name))[type_name]
    except (ImportError, AttributeError, KeyError, TypeError) as exc:
        pytest.fail(_changed(what, where, exc))


@pytest.mark.bags
def test_mcap_ros2_dynamic_serializer_writes_the_cdr_bytes_of_a_string():
    encode = _serializer("std_msgs/msg/String")
    text = "robot"
    # uint32 length including the NUL, the bytes, the NUL
    expected = CDR_LE + struct.pack("<I", len(text) + 1) + text.encode() + b"\x00"
    got = encode({"data": text})
    assert got[: len(expected)] == expected and set(got[len(expected) :]) <= {0}, _changed(
        "the CDR bytes of mcap_ros2._dynamic.serialize_dynamic", "wbt_ros/bags/mcap_io.py"
    )


@pytest.mark.bags
def test_mcap_ros2_dynamic_serializer_matches_the_public_writer_and_decoder():
    """The private encoder gives what mcap_ros2's public Writer writes and its decoder reads."""
    encode = _serializer("std_msgs/msg/Float64MultiArray")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from mcap_ros2.writer import Writer

    from wbt_ros.bags.ros2msg import full_definition

    message = {"layout": {"dim": [{"label": "report", "size": 2, "stride": 2}], "data_offset": 0}, "data": [0.25, 6.5]}
    buf = io.BytesIO()
    writer = Writer(buf)
    schema = writer.register_msgdef("std_msgs/msg/Float64MultiArray", full_definition("std_msgs/msg/Float64MultiArray"))
    writer.write_message("t", schema, message, log_time=1)
    writer.finish()
    buf.seek(0)
    [(schema_record, _, raw, decoded)] = [
        (s, c, m.data, d)
        for s, c, m, d in make_reader(buf, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
    ]
    where = "wbt_ros/bags/mcap_io.py (BagWriter._encoder)"
    assert encode(message) == raw, _changed("mcap_ros2._dynamic vs mcap_ros2.writer.Writer", where)
    assert list(decoded.data) == [0.25, 6.5] and decoded.layout.dim[0].label == "report", _changed(
        "mcap_ros2 decoding of what _dynamic encodes", where
    )
    assert schema_record.name == "std_msgs/msg/Float64MultiArray"


@pytest.mark.bags
@pytest.mark.ros
def test_mcap_ros2_dynamic_serializer_writes_what_a_ros_publisher_sends():
    """rclpy reads the bag's bytes as the message a live publisher would send, of the same size.

    (Not byte-equal: Fast-CDR leaves its alignment padding uninitialised, mcap_ros2 writes zeros.)
    """
    encode = _serializer("std_msgs/msg/Float64MultiArray")
    pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray(data=[0.25, 6.5])
    msg.layout.dim = [MultiArrayDimension(label="report", size=2, stride=2)]
    as_dict = {"layout": {"dim": [{"label": "report", "size": 2, "stride": 2}], "data_offset": 0}, "data": [0.25, 6.5]}
    ours = encode(as_dict)
    where = "wbt_ros/bags/mcap_io.py (BagWriter._encoder)"
    assert deserialize_message(ours, Float64MultiArray) == msg, _changed(
        "mcap_ros2._dynamic's CDR (rclpy reads it as another message)", where
    )
    assert len(ours) == len(serialize_message(msg)), _changed("mcap_ros2._dynamic's CDR size", where)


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
