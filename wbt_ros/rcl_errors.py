"""rcl's error messages as one readable line.

rclpy raises ``RCLError`` / ``RCLInvalidROSArgsError`` (RuntimeErrors) whose text carries rcl's
own prefix and the C source location (``..., at /path/rcl/src/rcl/init.c:123``); a user needs
neither.  Used by the node's start-up (``wbt-node``) and by the bag tools' ROS sessions.
"""

from __future__ import annotations

_PREFIXES = ("failed to initialize rcl: ", "Failed to parse ROS arguments: ")


def rcl_reason(exc: BaseException) -> str:
    """``str(exc)`` without rcl's prefixes and without the C source location."""
    text = str(exc)
    for prefix in _PREFIXES:
        text = text.replace(prefix, "")
    return text.split(", at /")[0].strip()
