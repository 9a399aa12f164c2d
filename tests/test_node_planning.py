"""The node's look-ahead parameters (real rclpy, in-process): outputs equal the engine's planner."""

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from node_driver import Driver, script
from node_launch import launch, model_files, ros  # noqa: F401
from ros_fixtures import Probe, engine_for, unique_namespace
from wbt_ros.engine.lookahead import Planning
from wbt_ros.node.parameters import check_value


@pytest.fixture
def planned(model_files, launch):
    def wire(**params):
        path, model = model_files[0]
        ns = unique_namespace()
        node, probe = launch(
            ns, in_process=True, probe_type=Probe, model_file=str(path), diagnostics_period_s=0.1, **params
        )
        tracker = engine_for(model, params.get("objective", "wellbeing"), params.get("yield_cost", 0.0))
        driver = Driver(probe, tracker)
        return node, driver

    return wire


def test_node_publishes_the_look_ahead_recommendation_and_follows_run_time_changes(planned):
    node, driver = planned(
        objective="tradeoff",
        yield_cost=0.1,
        planning_horizon=3,
        planning_schedule="robot,scooter",
        planning_intentions="stated",
    )
    driver.tracker.set_planning(Planning(3, schedule=("robot", "scooter"), intentions="stated"))
    driver.start()
    driver.run(script(np.random.default_rng(11), 12))
    driver.check_recommendation()
    [result] = driver.probe.set_parameters(planning_horizon=2)
    assert result.successful
    driver.tracker.set_planning(Planning(2, schedule=("robot", "scooter"), intentions="stated"))
    driver.expect_extra(recommendation=1)
    driver.check_recommendation()
    [result] = driver.probe.set_parameters(planning_schedule="")
    assert result.successful
    driver.tracker.set_planning(Planning(2, p_scooter=0.5, intentions="stated"))
    driver.expect_extra(recommendation=1)
    driver.check_recommendation()
    driver.run(script(np.random.default_rng(12), 6))


@pytest.mark.parametrize(
    "name, value, reason",
    [
        ("planning_horizon", 0, "range"),
        ("planning_horizon", 2.0, "type"),
        ("planning_schedule", "robot,bus", "robot/scooter"),
        ("planning_intentions", "known", "must be one of"),
        ("planning_p_scooter", 1.5, "range"),
    ],
)
def test_bad_planning_parameters_are_refused_and_the_old_value_kept(planned, name, value, reason):
    node, driver = planned()
    driver.start()
    old = driver.probe.get_parameter(name)
    [result] = driver.probe.set_parameters(**{name: value})
    assert not result.successful and reason in result.reason
    assert driver.probe.get_parameter(name) == old
    driver.run(script(np.random.default_rng(2), 3))  # still the myopic engine


def test_planning_parameter_checks_are_pure():
    assert check_value("planning_horizon", 3) is None
    assert "must be in [1, 6]" in check_value("planning_horizon", 9)
    assert check_value("planning_schedule", "scooter") is None


def test_the_selected_model_plans_ahead_in_the_node(launch):
    """The shipped second model (its intention depends on the previous stated intention) with
    planning_horizon 3: the node publishes exactly the engine's look-ahead, from its own ip state."""
    from ros_fixtures import engine_for
    from wbt_ros.model import load_model
    from wbt_ros.paths import SELECTED_MODEL

    model = load_model(SELECTED_MODEL)
    ns = unique_namespace()
    _, probe = launch(
        ns,
        in_process=True,
        probe_type=Probe,
        model_file=str(SELECTED_MODEL),
        diagnostics_period_s=0.1,
        planning_horizon=3,
        planning_schedule="robot,scooter",
        planning_intentions="stated",
    )
    tracker = engine_for(model)
    tracker.set_planning(Planning(3, schedule=("robot", "scooter"), intentions="stated"))
    driver = Driver(probe, tracker)
    driver.start()
    driver.run(script(np.random.default_rng(21), 14))
    driver.check_recommendation()
    assert tracker.context != 0  # the run stated intentions: the ip state was in play
