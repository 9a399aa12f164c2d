"""``ros2 launch wbt_ros wbt.launch.py`` with the real Jazzy launch/launch_ros, in every mode
(plain, namespaced, a params file naming its own model, lifecycle with and without autostart,
respawn, a bad model, use_sim_time), and every ``ros2`` command docs/node.md shows, run verbatim
against the launched node and checked.  A minimal lifecycle manager (tests/lifecycle_manager.py)
brings the managed node up the way nav2's manager does with ``bond_timeout: 0.0``.

The tools are the unmodified upstream sources that ``bootstrap.py setup`` installs from
``../shared/ros-src`` (tests/ros2_tools.py); without them these tests skip with that reason.
Each test uses its own namespace except the two that run the docs' ``/scooter1`` commands.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ros2_tools import (
    PACKAGE_FOLDER,
    REPO_ROOT,
    ROS2,
    Launched,
    ament_prefix,
    require_ros2_tools,
    ros2,
    ros2_env,
    ros2_until,
    stop_daemon,
)

pytestmark = pytest.mark.colcon
LAUNCH_FILE = PACKAGE_FOLDER / "launch" / "wbt.launch.py"
NODE_DOC = REPO_ROOT / "docs" / "node.md"
ARGUMENTS = (
    "namespace",
    "params_file",
    "model_file",
    "use_sim_time",
    "lifecycle",
    "autostart",
    "respawn",
    "respawn_delay",
    "log_level",
)
NODE = "/scooter1/wbt_decision_support"
#: The ros2cli commands docs/node.md shows, in the order they run against one plain node, and
#: what each must print.  The set changes the objective, which the echo then shows.
DOCS_COMMANDS = (
    (f"ros2 param list {NODE}", "  objective\n"),
    (f"ros2 param get {NODE} objective", "String value is: wellbeing"),
    (f"ros2 param describe {NODE} yield_cost", "Max value: 2.0"),
    (f"ros2 param set {NODE} objective tradeoff", "Set parameter successful"),
    (f"ros2 service call {NODE}/reset std_srvs/srv/Trigger", "success=True"),
    ("ros2 topic echo --once /scooter1/wellbeing_trust/recommendation", "objective: tradeoff"),
    ("ros2 interface show wbt_msgs/msg/InteractionEvent", "uint8 KIND_CONTRIBUTOR = 1"),
)
#: ... and against the managed node, started without autostart.
DOCS_LIFECYCLE_COMMANDS = (
    (f"ros2 lifecycle get {NODE}", "unconfigured [1]"),
    (f"ros2 lifecycle set {NODE} configure", "Transitioning successful"),
    (f"ros2 lifecycle get {NODE}", "inactive [2]"),
    (f"ros2 lifecycle set {NODE} activate", "Transitioning successful"),
    (f"ros2 lifecycle get {NODE}", "active [3]"),
)
#: Streams until stopped: run, read until the node's status appears, then stopped.
DOCS_STREAMING = ("ros2 topic echo /diagnostics", "wbt_decision_support")


def test_launch_file_compiles():
    compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), "exec")


def test_every_ros2_command_the_node_doc_shows_is_run_here():
    doc = NODE_DOC.read_text()
    tested = {command for command, _ in DOCS_COMMANDS + DOCS_LIFECYCLE_COMMANDS} | {DOCS_STREAMING[0]}
    verbs = "(?:param|service|topic|lifecycle|interface|node)"
    shown = set(re.findall(rf"`(ros2 {verbs} [^`]+)`", doc))
    shown |= {m.strip() for m in re.findall(rf"^(ros2 {verbs} .+?)(?:#|$)", doc, re.M)}
    shown = {command for command in shown if "/" in command}  # whole commands, not "`ros2 param set`"
    assert shown, "docs/node.md shows no ros2 command"
    assert shown <= tested, f"shown in docs/node.md but not run here: {sorted(shown - tested)}"
    assert tested <= shown, f"run here but not shown in docs/node.md: {sorted(tested - shown)}"


def test_the_node_doc_says_the_launch_file_is_run_with_the_real_tools():
    section = NODE_DOC.read_text().split("## As a ROS 2 package", 1)[1]
    assert "has not been run" not in section and "never run" not in section
    assert "tests/test_launch_file.py" in section


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    require_ros2_tools()
    pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built (python3 bootstrap.py setup builds it)")
    prefix = ament_prefix(tmp_path_factory.mktemp("ament") / "prefix")
    environment = ros2_env(prefix)
    yield environment
    stop_daemon(environment)


@pytest.fixture
def launch(env, tmp_path):
    """Start ``ros2 launch wbt_ros wbt.launch.py ARGS``; every one started is stopped afterwards."""
    started: list[Launched] = []

    def start(*args: str) -> Launched:
        launched = Launched(["wbt_ros", "wbt.launch.py", *args], env, tmp_path / f"launch{len(started)}.log")
        started.append(launched)
        return launched

    yield start
    for launched in started:
        launched.stop()


def ready_model(text: str) -> Path:
    return Path(text.split("ready: model ", 1)[1].split(" (fingerprint", 1)[0])


def test_show_args_lists_every_launch_argument(env):
    out = ros2("ros2 launch wbt_ros wbt.launch.py --show-args", env)
    assert out.returncode == 0, out.stderr
    assert re.findall(r"^    '(\w+)':$", out.stdout, re.M) == list(ARGUMENTS)


def test_plain_namespaced_node_answers_every_ros2_command_of_the_docs(env, launch):
    launched = launch("namespace:=scooter1")
    text = launched.wait_for("ready:")
    assert "[scooter1.wbt_decision_support]" in text
    assert ready_model(text).name == "default_model.yaml"
    for command, expected in DOCS_COMMANDS:
        ros2_until(command, env, expected)  # again only while the daemon has not (re)discovered the node
    # the typed interface is served, and use_sim_time is the node's default (the argument is empty)
    info = ros2("ros2 topic info /scooter1/interaction/events", env)
    assert "Type: wbt_msgs/msg/InteractionEvent" in info.stdout and "Subscription count: 1" in info.stdout
    assert "Boolean value is: False" in ros2(f"ros2 param get {NODE} use_sim_time", env).stdout
    # --log-level went through ros_arguments: the node got it (no "unrecognized argument" error)
    assert "--log-level" not in launched.text().split("ready:", 1)[0]

    command, expected = DOCS_STREAMING
    echo = subprocess.Popen([str(ROS2), *command.split()[1:]], env=env, stdout=subprocess.PIPE, text=True)
    try:
        seen = ""
        for line in echo.stdout:  # /diagnostics comes once a second; the read ends at the node's status
            seen += line
            if expected in line:
                break
        assert expected in seen, seen
    finally:
        echo.send_signal(signal.SIGINT)
        try:
            echo.wait(timeout=20)
        except subprocess.TimeoutExpired:
            echo.kill()
            echo.wait()
    assert launched.stop() == 0, launched.text()


def test_ctrl_c_on_ros2_launch_stops_the_node_cleanly(env, launch):
    """The terminal's SIGINT to the group, then launch's own to the node (issue 28 item 8): the
    node exits 0 with no traceback, and launch says so (not "process has died")."""
    for round_ in range(3):
        launched = launch(f"namespace:=ctrlc{os.getpid()}_{round_}")
        launched.wait_for("ready:")
        assert launched.stop() == 0, launched.text()
        text = launched.text()
        assert "process has finished cleanly" in text, text
        assert "process has died" not in text and "Traceback" not in text and "KeyboardInterrupt" not in text, text


def test_lifecycle_without_autostart_waits_for_the_docs_lifecycle_commands(env, launch):
    launched = launch("namespace:=scooter1", "lifecycle:=true")
    launched.wait_for("process started with pid")
    (first, expected), *rest = DOCS_LIFECYCLE_COMMANDS
    ros2_until(first, env, expected)
    assert "ready:" not in launched.text()  # unconfigured: nothing loaded, nothing published
    for command, expected in rest:
        ros2_until(command, env, expected)
    launched.wait_for("ready:")  # activate logs it


def test_autostart_activates_once_and_a_deactivate_stays_deactivated(env, launch):
    node = "/auto1/wbt_decision_support"
    launched = launch("namespace:=auto1", "lifecycle:=true", "autostart:=true")
    launched.wait_for("ready:")
    ros2_until(f"ros2 lifecycle get {node}", env, "active [3]")
    # configuring -> inactive triggers activate; active -> inactive (an operator's deactivate) does not
    ros2_until(f"ros2 lifecycle set {node} deactivate", env, "Transitioning successful")
    ros2_until(f"ros2 lifecycle get {node}", env, "inactive [2]")
    assert launched.text().count("ready:") == 1


def test_respawn_restarts_a_killed_node(env, launch):
    launched = launch("namespace:=respawn1", "respawn:=true", "respawn_delay:=0.5")
    text = launched.wait_for("ready:")
    pid = int(re.search(r"\[wbt-node-1\]: process started with pid \[(\d+)\]", text).group(1))
    os.kill(pid, signal.SIGKILL)
    launched.wait_for("process started with pid", count=2)
    launched.wait_for("ready:", count=2)
    ros2_until("ros2 param get /respawn1/wbt_decision_support objective", env, "String value is: wellbeing")


def test_a_params_file_names_its_own_model_and_the_argument_overrides_it_only_when_given(env, launch, tmp_path):
    params = tmp_path / "own.yaml"
    params.write_text(
        "/**/wbt_decision_support:\n  ros__parameters:\n"
        f"    model_file: {REPO_ROOT / 'params' / 'selected_model.yaml'}\n    use_sim_time: true\n"
    )
    launched = launch(f"params_file:={params}")  # no namespace: /wbt_decision_support
    assert ready_model(launched.wait_for("ready:")).name == "selected_model.yaml"
    # use_sim_time left empty: the params file's value stands
    ros2_until("ros2 param get /wbt_decision_support use_sim_time", env, "Boolean value is: True")
    assert launched.stop() == 0

    given = REPO_ROOT / "params" / "default_model.yaml"
    launched = launch(f"params_file:={params}", f"model_file:={given}", "use_sim_time:=false", "namespace:=own2")
    assert ready_model(launched.wait_for("ready:")) == given
    ros2_until("ros2 param get /own2/wbt_decision_support use_sim_time", env, "Boolean value is: False")


def test_use_sim_time_argument_reaches_the_node(env, launch):
    launched = launch("namespace:=sim1", "use_sim_time:=true")
    launched.wait_for("ready:")
    ros2_until("ros2 param get /sim1/wbt_decision_support use_sim_time", env, "Boolean value is: True")


def test_a_bad_model_ends_the_node_and_the_launch_with_the_reason(env, launch, tmp_path):
    missing = tmp_path / "no_such_model.yaml"
    launched = launch("namespace:=bad1", f"model_file:={missing}")
    launched.wait_exit()
    text = launched.text()
    assert "process has died" in text and str(missing) in text, text
    assert "ready:" not in text and "Traceback" not in text


def test_a_bad_launch_argument_is_refused_before_anything_starts(env, launch):
    launched = launch("namespace:=bad2", "use_sim_time:=yes")
    assert launched.wait_exit() != 0
    text = launched.text()
    assert "use_sim_time:='yes': expected true or false" in text and "process started" not in text, text


def test_a_minimal_lifecycle_manager_brings_the_managed_node_up_as_nav2_would(env, launch):
    launched = launch("namespace:=mgr1", "lifecycle:=true")
    launched.wait_for("process started with pid")
    manager = subprocess.run(
        [sys.executable, str(REPO_ROOT / "tests" / "lifecycle_manager.py"), "/mgr1/wbt_decision_support"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert manager.returncode == 0, manager.stderr
    assert manager.stdout.splitlines() == ["/mgr1/wbt_decision_support: inactive", "/mgr1/wbt_decision_support: active"]
    launched.wait_for("ready:")
