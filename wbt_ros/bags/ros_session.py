"""Moved to :mod:`wbt_ros.ros_session` (the node's remote control uses it too, and node/ must not
import bags/).  Re-exported here for the bag tools' existing imports."""

from ..ros_session import RosSession, RosSessionError, ros_session

__all__ = ["RosSession", "RosSessionError", "ros_session"]
