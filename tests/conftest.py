"""Session-wide isolation: ROS tests use a random domain and stay on localhost, so parallel
runs on one machine never hear each other.  Set before anything imports rclpy."""

import os
import random

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
