"""``launch/wbt.launch.py`` without launch/launch_ros (no wheels exist for them, so the file is
NOT run here): it compiles, it imports and builds its LaunchDescription against a minimal
stand-in that only records what it is given, and what it names exists -- executables the
package installs, parameters the node declares, the installed parameter file, launch
arguments it declares itself."""

from __future__ import annotations

import importlib.util
import sys
import types
from importlib import metadata
from pathlib import Path

import pytest

from wbt_ros.contract import NODE_NAME
from wbt_ros.node.parameters import SPEC_BY_NAME

REPO_ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO_ROOT / "launch" / "wbt.launch.py"


class Recorded:
    """Any launch class: keeps its positional and keyword arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _kind(name: str) -> type:
    return type(name, (Recorded,), {})


class LaunchConfiguration(Recorded):
    @property
    def variable(self) -> str:
        return self.args[0]


@pytest.fixture
def stand_in(monkeypatch, tmp_path):
    """launch, launch_ros and ament_index_python as recording stand-ins; returns the share dir."""
    share = tmp_path / "share" / "wbt_ros"
    kinds = {
        "launch": {"LaunchDescription": _kind("LaunchDescription")},
        "launch.actions": {n: _kind(n) for n in ("DeclareLaunchArgument", "EmitEvent", "RegisterEventHandler")},
        "launch.conditions": {n: _kind(n) for n in ("IfCondition", "UnlessCondition")},
        "launch.events": {"matches_action": lambda action: ("matches", action)},
        "launch.substitutions": {
            "LaunchConfiguration": LaunchConfiguration,
            "PythonExpression": _kind("PythonExpression"),
        },
        "launch_ros": {},
        "launch_ros.actions": {n: _kind(n) for n in ("Node", "LifecycleNode")},
        "launch_ros.event_handlers": {"OnStateTransition": _kind("OnStateTransition")},
        "launch_ros.events": {},
        "launch_ros.events.lifecycle": {"ChangeState": _kind("ChangeState")},
        "ament_index_python": {},
        "ament_index_python.packages": {"get_package_share_directory": lambda pkg: str(tmp_path / "share" / pkg)},
    }
    for name, attrs in kinds.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        module.__path__ = []  # a package, so submodules resolve
        monkeypatch.setitem(sys.modules, name, module)
    return share


def load_description(share: Path):
    spec = importlib.util.spec_from_file_location("wbt_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, module.generate_launch_description()


def entities_of(description, kind: str) -> list:
    return [e for e in description.args[0] if type(e).__name__ == kind]


def test_launch_file_compiles():
    compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), "exec")


def test_launch_file_names_only_installed_executables_declared_parameters_and_its_own_arguments(stand_in):
    module, description = load_description(stand_in)
    nodes = entities_of(description, "Node") + entities_of(description, "LifecycleNode")
    assert [type(n).__name__ for n in nodes] == ["Node", "LifecycleNode"]
    scripts = {ep.name for ep in metadata.distribution("wbt_ros").entry_points if ep.group == "console_scripts"}
    declared = {a.args[0]: a.kwargs for a in entities_of(description, "DeclareLaunchArgument")}
    assert set(declared) == {"namespace", "params_file", "model_file", "lifecycle", "autostart", "log_level"}
    for node in nodes:
        kw = node.kwargs
        assert kw["package"] == "wbt_ros" and kw["name"] == NODE_NAME
        assert kw["executable"] in scripts, kw["executable"]
        params_file, overrides = kw["parameters"]
        assert params_file.variable == "params_file"
        assert set(overrides) <= set(SPEC_BY_NAME)  # only parameters the node declares
        for value in overrides.values():
            assert value.variable in declared
        assert kw["namespace"].variable in declared
        assert kw["condition"].args[0].variable == "lifecycle"
    assert {type(n.kwargs["condition"]).__name__: n.kwargs["executable"] for n in nodes} == {
        "UnlessCondition": "wbt-node",
        "IfCondition": "wbt-lifecycle-node",
    }

    # Defaults point into the installed share/wbt_ros, at files setup.py installs there.
    assert declared["params_file"]["default_value"] == str(stand_in / "params" / "scooter.yaml")
    assert declared["model_file"]["default_value"] == str(stand_in / "params" / "default_model.yaml")
    for name in ("scooter.yaml", "default_model.yaml"):
        assert (REPO_ROOT / "params" / name).exists()
    setup_text = (REPO_ROOT / "setup.py").read_text()
    assert 'glob("params/*.yaml")' in setup_text and 'glob("launch/*.launch.py")' in setup_text


def test_autostart_configures_then_activates_the_managed_node_only(stand_in):
    pytest.importorskip("lifecycle_msgs", reason="ROS 2 lifecycle_msgs (optional group 'ros') is not installed")
    from lifecycle_msgs.msg import Transition

    _, description = load_description(stand_in)
    (managed,) = entities_of(description, "LifecycleNode")
    (configure,) = entities_of(description, "EmitEvent")
    (handler,) = entities_of(description, "RegisterEventHandler")
    change = configure.kwargs["event"]
    assert change.kwargs["transition_id"] == Transition.TRANSITION_CONFIGURE
    assert change.kwargs["lifecycle_node_matcher"] == ("matches", managed)
    on_inactive = handler.args[0]
    assert on_inactive.kwargs["target_lifecycle_node"] is managed and on_inactive.kwargs["goal_state"] == "inactive"
    (activate,) = on_inactive.kwargs["entities"]
    assert activate.kwargs["event"].kwargs["transition_id"] == Transition.TRANSITION_ACTIVATE

    # The condition's PythonExpression, evaluated as launch would after substitution.
    expression = configure.kwargs["condition"].args[0].args[0]
    assert configure.kwargs["condition"] is handler.kwargs["condition"]

    def evaluate(**values):
        text = "".join(values[p.variable] if isinstance(p, LaunchConfiguration) else p for p in expression)
        return eval(text, {})  # noqa: S307 -- our own launch file's expression

    assert evaluate(lifecycle="true", autostart="true") is True
    assert evaluate(lifecycle="false", autostart="true") is False
    assert evaluate(lifecycle="true", autostart="false") is False


def test_the_node_doc_says_the_launch_file_was_not_run():
    doc = (REPO_ROOT / "docs" / "node.md").read_text()
    assert "ros2 launch wbt_ros wbt.launch.py" in doc
    assert "The launch file has not been run" in doc.split("ros2 launch wbt_ros wbt.launch.py", 1)[1][:3000]
