"""ROS interface type names -> rclpy classes, so the node never names a message package.

Imported lazily by type name (``"std_msgs/msg/String"``, ``"std_srvs/srv/Trigger"``): only the
interfaces a caller actually uses are loaded.
"""

from __future__ import annotations

import importlib
from functools import cache

DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
TRIGGER_TYPE = "std_srvs/srv/Trigger"


@cache
def interface_class(type_name: str) -> type:
    """``"pkg/msg/Name"`` or ``"pkg/srv/Name"`` -> the generated rclpy class."""
    try:
        package, kind, name = type_name.split("/")
    except ValueError:
        raise ValueError(f"interface type {type_name!r} is not of the form 'pkg/msg/Name'") from None
    module = importlib.import_module(f"{package}.{kind}")
    return getattr(module, name)
