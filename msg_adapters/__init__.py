"""The only code in wbt_ros that knows ROS message types.

Pure functions between ROS messages and engine values, duck-typed on message fields
(``msg.data``, ``msg.layout.dim``) so the same function accepts an rclpy message and a
message decoded from an MCAP file by ``mcap-ros2-support``:

* :mod:`msg_adapters.inputs`: the five input topics -> engine events
  (:func:`~msg_adapters.inputs.event_from_message`, :class:`~msg_adapters.inputs.InvalidMessage`).
* :mod:`msg_adapters.layouts`: the labelled ``Float64MultiArray`` layouts of the outputs.
* :mod:`msg_adapters.outputs`: engine outputs (Recommendation, Belief, Summary) -> rclpy
  messages, and published messages -> plain numbers again (for tests, bags and planners).
* :mod:`msg_adapters.query`: the question worth asking the rider -> ``wbt_msgs/Query``, and back.
* :mod:`msg_adapters.diagnostics`: the node's status -> ``diagnostic_msgs/DiagnosticArray``.
* :mod:`msg_adapters.typed` (``wbt_msgs``) and :mod:`msg_adapters.typed_cdr`: a serialized
  ``InteractionEvent`` read straight from its bytes in the common case (the node's raw subscription).
* :mod:`msg_adapters.ros_types`: ROS type names -> rclpy classes (the node names no package).

Adapters compute no probabilities; they only translate.
"""

from .inputs import INPUT_TOPICS, InvalidMessage, UnknownTopic, event_from_message, input_topic_of

__all__ = ["INPUT_TOPICS", "InvalidMessage", "UnknownTopic", "event_from_message", "input_topic_of"]
