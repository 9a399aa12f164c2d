"""Start one wbt_decision_support node: plain (``wbt-node``) or managed (``wbt-lifecycle-node``).

    ros2 launch wbt_ros wbt.launch.py namespace:=scooter1
    ros2 launch wbt_ros wbt.launch.py namespace:=scooter1 params_file:=/path/scooter.yaml
    ros2 launch wbt_ros wbt.launch.py model_file:=/path/model.yaml use_sim_time:=true
    ros2 launch wbt_ros wbt.launch.py lifecycle:=true                   # waits for a manager
    ros2 launch wbt_ros wbt.launch.py lifecycle:=true autostart:=true   # configures and activates

Arguments (``ros2 launch wbt_ros wbt.launch.py --show-args``):

* ``namespace`` (default: none; one node per scooter, each in its own namespace);
* ``params_file`` (default: the installed ``share/wbt_ros/params/scooter.yaml``);
* ``model_file`` (default: empty = the params file's ``model_file``, else the node's own
  default, the shipped model; given, it overrides the params file's);
* ``use_sim_time`` (default: empty = the params file's, else false; ``true`` with ``/clock``);
* ``lifecycle`` (false), ``autostart`` (false; with lifecycle:=true, send configure once the
  process has started and activate once it is inactive, as nav2_lifecycle_manager would);
* ``respawn`` (false; restart the process when it exits), ``respawn_delay`` (2.0 s); a
  respawned managed node starts unconfigured and waits for its manager (autostart acts once);
* ``log_level`` (info), passed as ``--ros-args --log-level``.

Run by tests/test_launch_file.py with the real Jazzy ``launch``/``launch_ros`` (every mode).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessStart
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

PACKAGE = "wbt_ros"
NODE_NAME = "wbt_decision_support"


def _flag(context, name: str) -> bool | None:
    """A true/false launch argument; None when left empty. Anything else stops the launch."""
    value = LaunchConfiguration(name).perform(context).strip().lower()
    if value == "":
        return None
    if value not in ("true", "false"):
        raise ValueError(f"launch argument {name}:={value!r}: expected true or false")
    return value == "true"


def _nodes(context):
    """The node action(s), once the arguments are known (only given ones override the params file)."""
    overrides: dict[str, object] = {}
    model_file = LaunchConfiguration("model_file").perform(context).strip()
    if model_file:
        overrides["model_file"] = model_file
    use_sim_time = _flag(context, "use_sim_time")
    if use_sim_time is not None:
        overrides["use_sim_time"] = use_sim_time
    respawn_delay = LaunchConfiguration("respawn_delay").perform(context)
    try:
        delay = float(respawn_delay)
    except ValueError:
        raise ValueError(f"launch argument respawn_delay:={respawn_delay!r}: expected seconds") from None
    if not 0.0 <= delay <= 3600.0:
        raise ValueError(f"launch argument respawn_delay:={delay}: expected 0 to 3600 s")
    common = dict(
        package=PACKAGE,
        name=NODE_NAME,
        namespace=LaunchConfiguration("namespace"),
        output="screen",
        parameters=[LaunchConfiguration("params_file"), *([overrides] if overrides else [])],
        ros_arguments=["--log-level", LaunchConfiguration("log_level")],
        respawn=bool(_flag(context, "respawn")),
        respawn_delay=delay,
    )
    if not _flag(context, "lifecycle"):
        return [Node(executable="wbt-node", **common)]
    managed = LifecycleNode(executable="wbt-lifecycle-node", **common)
    if not _flag(context, "autostart"):
        return [managed]

    def change(transition_id: int) -> EmitEvent:
        return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(managed), transition_id=transition_id))

    # Once: launch_ros sends a respawned process's configure before its service is matched and
    # never retries it (the request is lost), so a respawned managed node waits for its manager.
    configure_on_start = RegisterEventHandler(
        OnProcessStart(target_action=managed, on_start=[change(Transition.TRANSITION_CONFIGURE)], handle_once=True)
    )
    # configuring -> inactive only: a later deactivate (active -> inactive) stays deactivated
    activate_when_configured = RegisterEventHandler(
        OnStateTransition(
            target_lifecycle_node=managed,
            start_state="configuring",
            goal_state="inactive",
            entities=[change(Transition.TRANSITION_ACTIVATE)],
        )
    )
    return [configure_on_start, activate_when_configured, managed]


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    arguments = [
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node (one per scooter)"),
        DeclareLaunchArgument(
            "params_file",
            default_value=os.path.join(share, "params", "scooter.yaml"),
            description="ROS parameter file for wbt_decision_support",
        ),
        DeclareLaunchArgument(
            "model_file",
            default_value="",
            description="fitted model file; empty: the params file's model_file (else the shipped model)",
        ),
        DeclareLaunchArgument(
            "use_sim_time", default_value="", description="true: ROS time from /clock; empty: the params file's"
        ),
        DeclareLaunchArgument(
            "lifecycle", default_value="false", description="start the managed (lifecycle) node wbt-lifecycle-node"
        ),
        DeclareLaunchArgument(
            "autostart",
            default_value="false",
            description="lifecycle:=true only: configure at process start, then activate",
        ),
        DeclareLaunchArgument("respawn", default_value="false", description="restart the node's process when it exits"),
        DeclareLaunchArgument("respawn_delay", default_value="2.0", description="seconds before a respawn"),
        DeclareLaunchArgument("log_level", default_value="info", description="rcl log level"),
    ]
    return LaunchDescription([*arguments, OpaqueFunction(function=_nodes)])
