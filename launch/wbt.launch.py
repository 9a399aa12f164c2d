"""Start one wbt_decision_support node: plain (``wbt-node``) or managed (``wbt-lifecycle-node``).

    ros2 launch wbt_ros wbt.launch.py namespace:=scooter1
    ros2 launch wbt_ros wbt.launch.py namespace:=scooter1 params_file:=/path/scooter.yaml \\
        model_file:=/path/model.yaml
    ros2 launch wbt_ros wbt.launch.py lifecycle:=true                   # waits for a manager
    ros2 launch wbt_ros wbt.launch.py lifecycle:=true autostart:=true   # configures and activates

Arguments: ``namespace`` (default: none; one node per scooter, each in its own namespace),
``params_file`` (default: the installed ``share/wbt_ros/params/scooter.yaml``), ``model_file``
(default: the installed ``share/wbt_ros/params/default_model.yaml``; overrides the params
file's), ``lifecycle`` (false), ``autostart`` (false; with lifecycle:=true, send
configure and then activate, as nav2_lifecycle_manager would), ``log_level`` (info).

NOT RUN in this repository's tests: launch and launch_ros have no pip wheels. The tests compile
this file, import it with a minimal stand-in for launch/launch_ros, and check that it names only
executables the package installs and parameters the node declares.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition, UnlessCondition
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

from launch import LaunchDescription

PACKAGE = "wbt_ros"
NODE_NAME = "wbt_decision_support"


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    namespace = LaunchConfiguration("namespace")
    params_file = LaunchConfiguration("params_file")
    model_file = LaunchConfiguration("model_file")
    lifecycle = LaunchConfiguration("lifecycle")
    autostart = LaunchConfiguration("autostart")
    log_level = LaunchConfiguration("log_level")

    arguments = [
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node (one per scooter)"),
        DeclareLaunchArgument(
            "params_file",
            default_value=os.path.join(share, "params", "scooter.yaml"),
            description="ROS parameter file for wbt_decision_support",
        ),
        DeclareLaunchArgument(
            "model_file",
            default_value=os.path.join(share, "params", "default_model.yaml"),
            description="fitted model file (overrides the params file's model_file)",
        ),
        DeclareLaunchArgument(
            "lifecycle", default_value="false", description="start the managed (lifecycle) node wbt-lifecycle-node"
        ),
        DeclareLaunchArgument(
            "autostart", default_value="false", description="lifecycle:=true only: configure and activate at once"
        ),
        DeclareLaunchArgument("log_level", default_value="info", description="rcl log level"),
    ]
    common = dict(
        package=PACKAGE,
        name=NODE_NAME,
        namespace=namespace,
        output="screen",
        parameters=[params_file, {"model_file": model_file}],
        arguments=["--ros-args", "--log-level", log_level],
    )

    plain = Node(executable="wbt-node", condition=UnlessCondition(lifecycle), **common)
    managed = LifecycleNode(executable="wbt-lifecycle-node", condition=IfCondition(lifecycle), **common)
    autostarting = IfCondition(PythonExpression(["'", lifecycle, "' == 'true' and '", autostart, "' == 'true'"]))
    configure = EmitEvent(
        event=ChangeState(
            lifecycle_node_matcher=matches_action(managed), transition_id=Transition.TRANSITION_CONFIGURE
        ),
        condition=autostarting,
    )
    activate_when_inactive = RegisterEventHandler(
        OnStateTransition(
            target_lifecycle_node=managed,
            goal_state="inactive",
            entities=[
                EmitEvent(
                    event=ChangeState(
                        lifecycle_node_matcher=matches_action(managed), transition_id=Transition.TRANSITION_ACTIVATE
                    )
                )
            ],
        ),
        condition=autostarting,
    )
    return LaunchDescription([*arguments, plain, managed, activate_when_inactive, configure])
