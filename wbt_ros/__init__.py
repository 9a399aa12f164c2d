"""wbt_ros: live well-being and trust belief tracking and yield/unyield decision support.

The package is layered so that the runtime path stays light:

* ``wbt_ros.model``   -- the one model definition (variables, bins, both DBN structures,
  CPDs with explicit parent order) and the versioned model file.
* ``wbt_ros.engine``  -- numpy-only exact filtering, prediction and decisions.
* ``wbt_ros.fitting`` -- offline fitting/evaluation (pgmpy, pandas; imported lazily).
* ``wbt_ros.node``    -- the ROS 2 node (rclpy); message types live in ``msg_adapters``.
"""

__version__ = "0.2.0"
