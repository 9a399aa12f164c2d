"""Offline replay: committed bags equal their goldens on the shipped model; the scenario tool
regenerates them byte for byte; replay agrees with the engine driven directly; the
bad-input policy (reject-and-continue, skip unrelated topics, refuse wrong types)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")

from raw_mcap import INT32_7, ROBOT, YIELD, write_raw_mcap
from wbt_ros.bags import scenarios
from wbt_ros.bags.golden_compare import ABS_TOL, REL_TOL, goldens_match, rows_differ, values_differ
from wbt_ros.bags.mcap_io import BagError, BagWriter, read_bag
from wbt_ros.bags.replay import ROW_FIELDS, replay_offline
from wbt_ros.bags.replay_table import file_sha256, read_golden
from wbt_ros.engine import BeliefTracker, Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.engine.kernels import CompiledModel
from wbt_ros.engine.prediction import scooter_curve
from wbt_ros.model import load_model
from wbt_ros.model.model_file import random_model
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT

# scenario bags (rosbag2 folders); recorded/ holds recordings of the node (tests/test_bags_node_outputs.py)
RECORDED = "recorded"
BAGS = sorted(p for p in BAG_DIR.iterdir() if p.is_dir() and not p.name.startswith(".") and p.name != RECORDED)
WBT = [sys.executable, "-m", "wbt_ros.cli"]


@pytest.fixture(scope="module")
def shipped_model():
    return load_model(DEFAULT_MODEL)


def test_bag_catalogue_is_complete():
    names = {p.name for p in BAGS}
    assert len([n for n in names if n.startswith("study_")]) == 32
    assert {
        "fig5_yield_aligned",
        "fig5_yield_not_aligned",
        "fig5_unyield_aligned",
        "fig5_unyield_not_aligned",
        "trip_mixed",
        "demo",
        "rejected_inputs",
    } <= names
    for p in BAGS:
        assert (BAG_DIR / f"{p.name}.golden.json").exists(), p.name
        assert sorted(f.name for f in p.iterdir()) == sorted([f"{p.name}_0.mcap", "metadata.yaml"]), p.name
    readme = (BAG_DIR / "README.md").read_text()
    assert all(f"`{p.name}/`" in readme for p in BAGS)


@pytest.mark.parametrize("bag_path", BAGS, ids=[p.name for p in BAGS])
def test_offline_replay_of_each_committed_bag_equals_its_golden(bag_path, shipped_model):
    golden = read_golden(BAG_DIR / f"{bag_path.name}.golden.json")
    result = replay_offline(
        bag_path, shipped_model, golden["objective"], golden["yield_cost"], golden["report_sd_bins"]
    )
    assert golden["model_fingerprint"] == shipped_model.fingerprint() == result.model_fingerprint
    assert golden["bag_sha256"] == file_sha256(bag_path)
    assert golden["columns"] == list(ROW_FIELDS)
    # Written on another CPU: discrete fields exact, floats within 1e-12 (wbt_ros.bags.golden_compare).
    assert rows_differ([r.as_dict() for r in result.rows], golden["rows"]) == []


def test_golden_comparison_fails_on_1e9_and_passes_on_1_ulp(shipped_model):
    """The tolerance absorbs another CPU's last bit but still catches a real change."""
    import math

    golden = read_golden(BAG_DIR / "demo.golden.json")
    got = [r.as_dict() for r in replay_offline(BAG_DIR / "demo", shipped_model).rows]
    assert rows_differ(got, golden["rows"]) == []
    for field in ("eu_unyield", "mean_w", "sd_t"):
        want = float(golden["rows"][7][field])
        for nudge, fails in (
            (math.nextafter(want, 2.0) - want, False),
            (-math.ulp(want), False),
            (1e-9, True),
            (-1e-9, True),
            (10 * (ABS_TOL + REL_TOL * abs(want)), True),
        ):
            got[7][field] = want + nudge
            diff = rows_differ(got, golden["rows"])
            assert bool(diff) == fails, (field, nudge, diff)
            if fails:
                assert diff[0].startswith(f"rows[7].{field}: ")
        got[7][field] = want
    got[7]["p_w"] = got[7]["p_w"][:5]  # a shorter marginal is a discrete difference
    assert rows_differ(got, golden["rows"]) == ["rows[7].p_w: 5 items != 6"]
    got[7]["p_w"] = list(golden["rows"][7]["p_w"])
    got[7]["recommendation"] = "unyield" if golden["rows"][7]["recommendation"] == "yield" else "yield"
    assert len(rows_differ(got, golden["rows"])) == 1  # discrete fields compare exactly


def test_a_golden_from_another_cpu_with_every_float_a_few_ulps_off_still_matches(shipped_model):
    """What another CPU's SIMD kernels do to a whole golden: every float moved by up to 4 ulps."""
    import math

    def nudge(value, k):
        if isinstance(value, float):
            for _ in range(k % 5):
                value = math.nextafter(value, math.inf if k % 2 else -math.inf)
            return value
        if isinstance(value, list):
            return [nudge(v, k + i) for i, v in enumerate(value)]
        return value

    golden = read_golden(BAG_DIR / "trip_mixed.golden.json")["rows"]
    other_cpu = [{key: nudge(v, n + i) for i, (key, v) in enumerate(row.items())} for n, row in enumerate(golden)]
    assert other_cpu != golden
    got = [r.as_dict() for r in replay_offline(BAG_DIR / "trip_mixed", shipped_model).rows]
    assert rows_differ(got, other_cpu) == []


def test_scenario_tool_regenerates_the_committed_files(tmp_path):
    """Bags and the catalogue byte for byte; goldens (floats from another CPU) within 1e-12."""
    scenarios.generate(tmp_path, DEFAULT_MODEL)
    produced = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    committed = sorted(
        p.relative_to(BAG_DIR)
        for p in BAG_DIR.rglob("*")
        if p.is_file()
        and not any(part.startswith(".") for part in p.relative_to(BAG_DIR).parts)
        and p.relative_to(BAG_DIR).parts[0] != RECORDED
    )
    assert produced == committed
    for name in produced:
        if name.name.endswith(".golden.json"):
            assert goldens_match(read_golden(tmp_path / name), read_golden(BAG_DIR / name)), name
        else:
            assert (tmp_path / name).read_bytes() == (BAG_DIR / name).read_bytes(), name


def test_scenario_tool_keeps_a_golden_that_differs_only_in_the_last_bit(tmp_path):
    """Regenerating on another CPU must not churn the goldens; a real change is still written."""
    import json
    import math

    scenarios.generate(tmp_path, DEFAULT_MODEL)
    golden = tmp_path / "demo.golden.json"
    text = golden.read_text()
    doc = json.loads(text)
    col = doc["columns"].index("eu_unyield")
    value = doc["rows"][3][col]
    other_cpu = text.replace(repr(value), repr(math.nextafter(value, 2.0)), 1)
    assert other_cpu != text
    golden.write_text(other_cpu)
    assert scenarios.generate(tmp_path, DEFAULT_MODEL, check=True) == []
    assert scenarios.generate(tmp_path, DEFAULT_MODEL) == [] and golden.read_text() == other_cpu
    golden.write_text(text.replace(repr(value), repr(value + 1e-9), 1))
    assert scenarios.generate(tmp_path, DEFAULT_MODEL, check=True) == ["demo.golden.json"]


def test_scenario_check_mode_reports_a_changed_golden_and_writes_nothing(tmp_path):
    scenarios.generate(tmp_path, DEFAULT_MODEL)
    golden = tmp_path / "demo.golden.json"
    golden.write_text(golden.read_text().replace('"wellbeing"', '"trust"'))
    assert scenarios.generate(tmp_path, DEFAULT_MODEL, check=True) == ["demo.golden.json"]
    assert '"trust"' in golden.read_text()


def _direct_events(scenario):
    """The scenario's messages as engine events, built without bags or adapters."""
    action = {"yield": 1, "unyield": 0}
    out = []
    for event in scenario.events:
        for topic, value in event:
            kind = topic.rsplit("/", 1)[-1]
            if kind == "contributor":
                out.append(Contributor(value))
            elif kind == "robot_action":
                out.append(RobotAction(action[value]))
            elif kind == "rider_intention":
                out.append(RiderIntention(action[value]))
            elif kind == "scooter_action":
                out.append(ScooterAction(action[value]))
            else:
                w, t = value
                out.append(RiderReport(w or None, t or None))
    return out


@pytest.mark.parametrize(
    "scenario",
    [s for s in scenarios.all_scenarios() if s.group not in ("rejections", "typed")],  # typed: tests/test_bags_typed.py
    ids=lambda s: s.name,
)
def test_bag_replay_equals_the_engine_driven_directly_with_the_same_events(scenario, shipped_model):
    tracker = BeliefTracker(shipped_model)
    expected = []
    for ev in _direct_events(scenario):
        tracker.apply(ev)
        expected.append((tracker.summary().mean_w, tracker.summary().mean_t, tracker.recommend().action_name))
    golden = read_golden(BAG_DIR / f"{scenario.name}.golden.json")["rows"][1:]
    assert values_differ([(r["mean_w"], r["mean_t"], r["recommendation"]) for r in golden], expected) == []


@pytest.mark.parametrize("action,aligned", [(1, True), (1, False), (0, True), (0, False)])
def test_fig5_bags_trace_the_papers_scooter_curve(action, aligned, shipped_model):
    name = f"fig5_{'yield' if action else 'unyield'}_{'aligned' if aligned else 'not_aligned'}"
    rows = read_golden(BAG_DIR / f"{name}.golden.json")["rows"]
    after_each_event = [r for r in rows if r["topic"] == "interaction/scooter_action"]
    curve = scooter_curve(CompiledModel.from_model(shipped_model), action, aligned, n_events=10)
    got_w = np.array([r["mean_w"] for r in after_each_event])
    got_t = np.array([r["mean_t"] for r in after_each_event])
    assert np.allclose(got_w, np.asarray(curve["w"])[-10:], rtol=1e-12, atol=1e-12)
    assert np.allclose(got_t, np.asarray(curve["t"])[-10:], rtol=1e-12, atol=1e-12)


def test_rejected_messages_leave_the_belief_unchanged_and_replay_continues(shipped_model):
    result = replay_offline(BAG_DIR / "rejected_inputs", shipped_model)
    rows = result.rows
    rejected = [r for r in rows if r.status == "rejected"]
    assert len(rejected) == 8
    numeric = [f for f in ROW_FIELDS if f.startswith(("mean", "sd", "eu", "p_"))]
    for r in rejected:
        before = rows[r.index - 1]
        assert [getattr(r, f) for f in numeric] == [getattr(before, f) for f in numeric], r.event
        assert r.reason and not (r.belief_changed or r.recommendation_due)
    assert rows[-1].status == "accepted" and rows[-1].mean_w != rows[-2].mean_w  # kept going
    assert any("'/chatter'" in w and "skipped" in w for w in result.warnings)
    reasons = " | ".join(r.reason for r in rejected)
    for fragment in ("wrong case", "out of range", "no open decision", "second rider intention", "whitespace"):
        assert fragment in reasons


def _bag_with(tmp_path, topics, messages, name="x.mcap"):
    path = tmp_path / name
    with BagWriter(path) as w:
        for topic, type_name in topics:
            w.add_topic(topic, type_name)
        for t, (topic, msg) in enumerate(messages, 1):
            w.write(topic, msg, t * 1_000_000)
    return path


def test_a_known_input_topic_with_another_type_is_an_error(tmp_path):
    path = _bag_with(
        tmp_path,
        [("/interaction/robot_action", "std_msgs/msg/Float64MultiArray")],
        [("/interaction/robot_action", {"layout": {"dim": [], "data_offset": 0}, "data": [1.0]})],
    )
    with pytest.raises(BagError, match=r"'/interaction/robot_action'.*expects std_msgs/msg/String"):
        replay_offline(path, random_model(np.random.default_rng(0)))


def test_several_namespaces_need_a_choice_and_the_choice_selects_its_inputs(tmp_path):
    s = "std_msgs/msg/String"
    path = _bag_with(
        tmp_path,
        [
            ("/a/interaction/contributor", s),
            ("/a/interaction/robot_action", s),
            ("/b/interaction/contributor", s),
            ("/b/interaction/robot_action", s),
        ],
        [
            ("/a/interaction/contributor", {"data": "robot"}),
            ("/a/interaction/robot_action", {"data": "yield"}),
            ("/b/interaction/contributor", {"data": "robot"}),
            ("/b/interaction/robot_action", {"data": "unyield"}),
        ],
    )
    model = random_model(np.random.default_rng(1))
    with pytest.raises(BagError, match="several namespaces"):
        replay_offline(path, model)
    a, b = replay_offline(path, model, namespace="a"), replay_offline(path, model, namespace="/b")
    assert [r.value for r in a.rows[1:]] == ["robot", "yield"] and a.namespace == "/a"
    assert [r.value for r in b.rows[1:]] == ["robot", "unyield"]
    with pytest.raises(BagError, match="no input topics in namespace"):
        replay_offline(path, model, namespace="c")


def _run(*args, cwd=None):
    return subprocess.run([*WBT, *args], capture_output=True, text=True, cwd=cwd or REPO_ROOT, timeout=60)


def test_cli_replay_prints_one_row_per_message_and_writes_csv_and_json(tmp_path):
    bag = BAG_DIR / "study_rY_sYU_iYY"
    proc = _run("replay", str(bag), "--out", str(tmp_path / "r.json"))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("\n") >= 11 and "scooter_action: unyield" in proc.stdout
    assert (
        rows_differ(
            read_golden(tmp_path / "r.json")["rows"], read_golden(BAG_DIR / "study_rY_sYU_iYY.golden.json")["rows"]
        )
        == []
    )
    proc = _run(
        "replay",
        str(bag),
        "--quiet",
        "--objective",
        "tradeoff",
        "--yield-cost",
        "0.3",
        "--out",
        str(tmp_path / "r.csv"),
    )
    assert proc.returncode == 0, proc.stderr
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert lines[0].split(",")[:3] == ["index", "time_s", "topic"] and len(lines) == 12
    again = _run("replay", str(bag), "--quiet", "--out", str(tmp_path / "r.csv"))
    assert again.returncode == 2 and "refusing to overwrite" in again.stderr
    assert (tmp_path / "r.csv").read_text().splitlines() == lines


@pytest.mark.parametrize(
    "make, reason",
    [
        (lambda p: p.write_bytes((BAG_DIR / "demo" / "demo_0.mcap").read_bytes()[:4000]), "truncated"),
        (lambda p: p.write_text("name: not a bag\n"), "not an MCAP file"),
        (lambda p: None, "no such file"),
    ],
)
def test_cli_replay_of_a_bad_file_prints_one_line_and_writes_no_output(tmp_path, make, reason):
    bag = tmp_path / "bad.mcap"
    make(bag)
    proc = _run("replay", str(bag), "--out", str(tmp_path / "out.json"))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and reason in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"wbt replay: error: {bag}")
    assert proc.stdout == "" and not (tmp_path / "out.json").exists()


def test_cli_replay_warns_about_an_unrelated_topic_and_notes_rejections():
    proc = _run("replay", str(BAG_DIR / "rejected_inputs"), "--quiet")
    assert proc.returncode == 0
    assert "warning:" in proc.stderr and "/chatter" in proc.stderr
    assert "8 message(s) rejected" in proc.stderr


def test_an_unrelated_topic_with_an_unreadable_schema_is_skipped_not_fatal(tmp_path, shipped_model):
    """Replay decodes only the node's inputs: a foreign topic need not even parse."""
    weird, string = "foo_msgs/msg/Weird", "std_msgs/msg/String"
    path = write_raw_mcap(
        tmp_path / "mixed.mcap",
        {weird: b"this is :: not a msg definition [[[", string: None},
        [("/weird", weird), ("/interaction/contributor", string), ("/interaction/robot_action", string)],
        [(0, b"\xde\xad\xbe\xef"), (1, ROBOT), (2, YIELD)],
    )
    result = replay_offline(path, shipped_model)
    assert [r.value for r in result.rows[1:]] == ["robot", "yield"]
    assert any("'/weird'" in w for w in result.warnings)
    with pytest.raises(BagError, match="cannot parse ros2msg"):
        read_bag(path)  # a full read does try every schema


def test_demo_with_a_bad_bag_fails_in_one_line_before_starting_the_node(tmp_path):
    bad = tmp_path / "demo.mcap"
    bad.write_bytes((BAG_DIR / "demo" / "demo_0.mcap").read_bytes()[:-20])
    proc = _run("demo", "--bag", str(bad))
    assert proc.returncode == 2 and proc.stderr.startswith(f"wbt demo: error: {bad}: ")
    assert "truncated" in proc.stderr and proc.stderr.count("\n") == 1 and "starting wbt-node" not in proc.stdout


def test_recorded_node_outputs_are_skipped_silently(tmp_path, shipped_model):
    s, a = "std_msgs/msg/String", "std_msgs/msg/Float64MultiArray"
    path = _bag_with(
        tmp_path,
        [
            ("/interaction/contributor", s),
            ("/wellbeing_trust/recommended_action", s),
            ("/wellbeing_trust/summary", a),
            ("/interaction/robot_action", s),
        ],
        [
            ("/wellbeing_trust/recommended_action", {"data": "yield"}),
            ("/interaction/contributor", {"data": "robot"}),
            ("/wellbeing_trust/summary", {"layout": {"dim": [], "data_offset": 0}, "data": [0.5] * 7}),
            ("/interaction/robot_action", {"data": "unyield"}),
        ],
    )
    result = replay_offline(path, shipped_model)
    assert result.warnings == []
    assert [r.topic for r in result.rows[1:]] == ["interaction/contributor", "interaction/robot_action"]
    assert result.rows[1].time_s == 0.0 and result.rows[2].time_s == 0.002  # from the first input


def test_replay_reads_a_bag_folder_and_its_bare_mcap_file_alike(shipped_model):
    folder = BAG_DIR / "trip_mixed"
    from_folder = replay_offline(folder, shipped_model)
    from_file = replay_offline(folder / "trip_mixed_0.mcap", shipped_model)
    assert [r.as_dict() for r in from_folder.rows] == [r.as_dict() for r in from_file.rows]
    assert len(from_folder.rows) == 20
    proc = _run("replay", str(folder / "trip_mixed_0.mcap"), "--quiet")
    assert proc.returncode == 0, proc.stderr


def test_an_input_topic_with_a_second_channel_of_another_type_is_an_error_naming_both(tmp_path):
    """An Int32 channel beside the String one on interaction/robot_action must not be read as Strings."""
    string, int32 = "std_msgs/msg/String", "std_msgs/msg/Int32"
    path = write_raw_mcap(
        tmp_path / "two_types.mcap",
        {string: None, int32: b"int32 data\n"},
        [
            ("/interaction/contributor", string),
            ("/interaction/robot_action", string),
            ("/interaction/robot_action", int32),
        ],
        [(0, ROBOT), (1, YIELD), (2, INT32_7)],
    )
    with pytest.raises(
        BagError,
        match=r"'/interaction/robot_action'.*two types, std_msgs/msg/String and "
        r"std_msgs/msg/Int32",
    ):
        replay_offline(path, random_model(np.random.default_rng(0)))
    proc = _run("replay", str(path), "--quiet")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "std_msgs/msg/String" in proc.stderr and "std_msgs/msg/Int32" in proc.stderr
