"""The parameter values a node was started with (``--params-file``, ``-p``), which rclpy keeps
only in the private attribute ``Node._parameter_overrides`` (rclpy 7.1, ROS 2 Jazzy).

The node needs them twice: to quote the value a user gave when ``declare_parameter`` refuses
its type, and to warn about given parameters it does not know (a misspelt name would otherwise
be ignored in silence).  rclpy has no public accessor, and re-parsing the arguments and files
ourselves would repeat rcl's namespace and wildcard rules.  So the private attribute is read in
this one place; ``tests/test_private_apis.py`` fails with a clear message if rclpy changes it,
and the ``ros`` extra bounds rclpy below the next major version.  Should it vanish at run time
anyway, the node logs one warning and carries on without the unknown-parameter check.
"""

from __future__ import annotations

from typing import Any

#: The private rclpy attribute (dict: parameter name -> rclpy.parameter.Parameter).
PRIVATE_ATTRIBUTE = "_parameter_overrides"


def parameter_overrides(node: Any) -> dict[str, Any] | None:
    """Name -> ``rclpy.parameter.Parameter`` given at start-up; None if rclpy no longer has it."""
    overrides = getattr(node, PRIVATE_ATTRIBUTE, None)
    return overrides if isinstance(overrides, dict) else None


def given_parameters(node: Any) -> dict[str, Any]:
    """:func:`parameter_overrides`, or ``{}`` after one warning on the node's logger."""
    overrides = parameter_overrides(node)
    if overrides is not None:
        return overrides
    if not getattr(node, "_wbt_warned_overrides", False):
        node._wbt_warned_overrides = True
        node.get_logger().warning(
            f"this rclpy has no Node.{PRIVATE_ATTRIBUTE}: given parameter values cannot be quoted in errors "
            "and unknown parameters are not reported (see wbt_ros/node/parameter_overrides.py)"
        )
    return {}
