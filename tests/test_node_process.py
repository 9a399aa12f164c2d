"""The decision node as a subprocess (``python -m wbt_ros.node`` / ``wbt-node``): readiness,
outputs equal to the engine's, crash recovery from the checkpoint, throttled warnings, and
one-line start-up failures."""

import signal
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from node_driver import Driver, script
from node_launch import launch, model_files, ros  # noqa: F401
from ros_fixtures import REPO_ROOT, Probe, engine_for, run_node_cli, unique_namespace
from wbt_ros.engine import RobotAction


def test_subprocess_node_is_ready_fast_follows_the_engine_and_never_imports_pgmpy_or_pandas(model_files, launch):
    path, model = model_files[0]
    ns = unique_namespace("p")
    node, probe = launch(
        ns, probe_type=Probe, python_flags=("-X", "importtime"), model_file=path, objective="tradeoff", yield_cost=0.1
    )
    driver = Driver(probe, engine_for(model, "tradeoff", 0.1))
    driver.start()
    driver.run(script(np.random.default_rng(30), 12))
    assert node.stop(signal.SIGINT) == 0
    log = node.log()
    assert "ready:" in log
    imported = {line.split("|")[-1].strip() for line in log.splitlines() if line.startswith("import time:")}
    assert "rclpy" in imported and "wbt_ros.engine.tracker" in imported  # the probe of imports works
    heavy = sorted(m for m in imported if m.split(".")[0] in ("pgmpy", "pandas"))
    assert heavy == [], f"the node imported {heavy}"


def test_kill_9_mid_sequence_then_restart_gives_the_uninterrupted_final_belief(model_files, launch, tmp_path):
    path, model = model_files[0]
    state = tmp_path / "belief.json"
    steps = script(np.random.default_rng(31), 16)
    # Cut inside an open decision so the protocol state must survive too.
    cut = (
        next(
            k
            for k, (topic, value, _) in enumerate(steps)
            if topic == "interaction/contributor" and value == "scooter" and k > len(steps) // 3
        )
        + 1
    )
    ns = unique_namespace("k")
    engine = engine_for(model)  # the uninterrupted run

    first, probe = launch(ns, probe_type=Probe, model_file=path, state_file=state)
    driver = Driver(probe, engine)
    driver.start()
    driver.run(steps[:cut])
    assert engine.decision_open
    first.kill9()
    assert first.proc.returncode == -signal.SIGKILL

    second, probe = launch(ns, probe_type=Probe, model_file=path, state_file=state)
    driver = Driver(probe, engine)
    driver.start()  # the restored recommendation for the open decision
    driver.run(steps[cut:])
    assert not list(tmp_path.glob("*.bad-*"))
    assert "restored belief from" in second.log()
    uninterrupted = engine_for(model)
    for _, _, event in steps:
        uninterrupted.apply(event)
    np.testing.assert_array_equal(engine.belief.wt, uninterrupted.belief.wt)


def test_rejections_warn_once_per_throttle_window_naming_topic_value_and_reason(model_files, launch, tmp_path):
    path, model = model_files[0]
    ns = unique_namespace("w")
    node, probe = launch(
        ns,
        probe_type=Probe,
        model_file=path,
        warn_throttle_s=60.0,
        diagnostics_period_s=0.1,
        executor="single_threaded",
    )  # the other executor than the default
    driver = Driver(probe, engine_for(model))
    driver.start()
    for value in ("Yield", "YIELD", "yield "):
        probe.send("interaction/robot_action", value)
    probe.send("interaction/rider_report", [float("nan"), 2.0])
    assert probe.wait_diagnostics(lambda d: d["values"]["inputs_rejected"] == "4")
    driver.step("interaction/robot_action", "yield", RobotAction(1))  # alive, belief unchanged by the above
    assert node.proc.poll() is None
    warnings = [line for line in node.log().splitlines() if "[WARN]" in line and "rejected" in line]
    assert len(warnings) == 2, warnings
    # one per topic; DDS orders messages per topic only, so the two topics' warnings may come in either order
    robot = [w for w in warnings if f"{ns}/interaction/robot_action:" in w]
    report = [w for w in warnings if f"{ns}/interaction/rider_report:" in w]
    assert len(robot) == 1 and len(report) == 1, warnings
    assert f"{ns}/interaction/robot_action: rejected value 'Yield': wrong case" in robot[0]
    assert f"{ns}/interaction/rider_report: rejected value [nan, 2.0]: wellbeing is NaN" in report[0]


def _node_with_parameter_files(launch, model_files, ns, *files):
    """A node process started with ``--params-file`` for each of ``files``, and a connected probe."""
    args = tuple(a for f in files for a in ("--params-file", str(f)))
    return launch(ns, probe_type=Probe, ros_args=args, model_file=model_files[0][0])


def test_shipped_parameter_file_is_accepted_and_its_values_apply(model_files, launch, tmp_path):
    custom = tmp_path / "custom.yaml"
    custom.write_text(
        "/**/wbt_decision_support:\n  ros__parameters:\n    objective: trust\n    yield_cost: 0.25\n"
        "    yeild_cost: 0.5\n"
    )
    node, probe = _node_with_parameter_files(
        launch,
        model_files,
        unique_namespace("y"),
        REPO_ROOT / "params" / "scooter.yaml",
        custom,
    )
    assert probe.get_parameter("objective") == "trust"
    assert probe.get_parameter("yield_cost") == 0.25
    assert probe.get_parameter("input_queue_depth") == 1000
    unknown = [line for line in node.log().splitlines() if "unknown parameter" in line]
    assert len(unknown) == 1 and "ignored: yeild_cost (" in unknown[0]  # the typo, nothing from scooter.yaml


def _one_error_line(result, *words):
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode != 0
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("wbt-node: error: ")
    for word in words:
        assert word in lines[0], lines[0]
    assert "Traceback" not in result.stdout + result.stderr


def _bad_model(tmp_path, text, name="bad_model.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", ["missing", "not_yaml", "bad_cpd"])
def test_bad_model_file_at_start_up_exits_non_zero_with_one_line(case, tmp_path, model_files):
    if case == "missing":
        path, words = tmp_path / "nowhere.yaml", ("not found",)
    elif case == "not_yaml":
        path, words = _bad_model(tmp_path, "kind: [unclosed\n"), ("not valid YAML",)
    else:
        text = model_files[0][0].read_text().replace("parents: ['t[k-1]']", "parents: ['w[k-1]']", 1)
        path, words = _bad_model(tmp_path, text), ("parents",)
    result = run_node_cli("--ros-args", "-p", f"model_file:={path}")
    _one_error_line(result, str(path), *words)


@pytest.mark.parametrize(
    "text, words",
    [
        ("/**:\n  ros__parameters:\n    objective: [unclosed\n", ("not valid YAML",)),
        ("just a string\n", ("expected a mapping",)),
        ("/**:\n  ros__parameters:\n    yield_cost: 1\n", ("yield_cost must be a double",)),
        ("/**:\n  ros__parameters:\n    objective: fastest\n", ("objective must be one of",)),
        ("/**:\n  ros__parameters:\n    diagnostics_period_s: 0.0\n", ("diagnostics_period_s must be in",)),
    ],
)
def test_bad_parameter_file_at_start_up_exits_non_zero_with_one_line(text, words, tmp_path, model_files):
    params = tmp_path / "params.yaml"
    params.write_text(text)
    wbt_node = Path(sys.executable).parent / "wbt-node"
    result = run_node_cli(
        "--ros-args",
        "--params-file",
        str(params),
        "-p",
        f"model_file:={model_files[0][0]}",
        executable=[str(wbt_node)] if wbt_node.exists() else None,
    )
    _one_error_line(result, *words)


def test_a_parameter_file_for_a_misspelt_node_name_is_warned_about(model_files, launch, tmp_path):
    """rcl ignores the section in silence; the node names the sections it found instead."""
    ns = unique_namespace("m")
    typo = tmp_path / "typo.yaml"
    typo.write_text("/**/wbt_decision_suport:\n  ros__parameters:\n    objective: trust\n")
    node, probe = _node_with_parameter_files(launch, model_files, ns, typo)
    assert probe.get_parameter("objective") == "wellbeing"  # not applied (rcl's behaviour) ...
    warned = [line for line in node.log().splitlines() if "[WARN]" in line and str(typo) in line]
    assert len(warned) == 1, node.log()  # ... but no longer in silence
    assert "no section applies to this node" in warned[0] and "'/**/wbt_decision_suport'" in warned[0]
    assert f"{ns}/wbt_decision_support" in warned[0]


def test_matching_parameter_file_sections_follow_rcl_wildcards():
    from wbt_ros.node.params_sections import sections_for, unmatched_file_warning

    doc = {
        "/**/wbt_decision_suport": {},
        "wbt_decision_support": {},
        "/*/wbt_decision_support": {},
        "/scooter1/wbt_decision_support": {},
        "/**": {},
    }
    assert sections_for(doc, "/wbt_decision_support") == ["wbt_decision_support", "/**"]
    assert sections_for(doc, "/scooter1/wbt_decision_support") == [
        "/*/wbt_decision_support",
        "/scooter1/wbt_decision_support",
        "/**",
    ]
    assert sections_for(doc, "/a/b/wbt_decision_support") == ["/**"]
    assert unmatched_file_warning("p.yaml", {"/**": {}}, "/x/wbt_decision_support") is None
    assert "sections found: 'wbt_decision_support'" in unmatched_file_warning(
        "p.yaml", {"wbt_decision_support": {}}, "/x/wbt_decision_support"
    )


def test_malformed_ros_args_are_a_usage_error_with_status_2():
    result = run_node_cli("--ros-args", "--frob")
    _one_error_line(result, "invalid ROS arguments")
    assert result.returncode == 2


@pytest.mark.parametrize("where", ["model", "params"])
def test_an_unsafe_yaml_tag_is_refused_as_not_allowed(where, tmp_path, model_files):
    bad = tmp_path / "evil.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    objective: !!python/object/apply:os.system ['true']\n")
    args = (
        ("-p", f"model_file:={bad}")
        if where == "model"
        else ("--params-file", str(bad), "-p", f"model_file:={model_files[0][0]}")
    )
    result = run_node_cli("--ros-args", *args)
    _one_error_line(result, str(bad), "YAML tag '!!python/object/apply:os.system'", "is not allowed")
    assert "not valid YAML" not in result.stderr and result.returncode == 1
