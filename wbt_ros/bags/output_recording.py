"""A committed bag of what the node publishes, made the ROS way, and its golden.

    python -m wbt_ros.bags.output_recording            # (re)record bag_replays/recorded/trip_mixed_node
    python -m wbt_ros.bags.output_recording --check    # record into a temp folder, compare with the golden

How it is made: ``wbt-node`` on the shipped model with ``use_sim_time:=true``; beside it the
recorder of ``wbt record --outputs`` (inputs, the four std_msgs outputs, ``recommendation``,
``belief_state``, ``/diagnostics``); then the input messages of ``bag_replays/trip_mixed`` are
replayed with their recorded stamps and the bag's time on ``/clock`` (``wbt replay --live
--clock``), and recording stops once the node has answered the last message.  Log times are
the recorder's receive times (wall clock), so a new recording is never byte-identical; what
is compared is its content.

The golden (``NAME.outputs.json``) holds the decoded outputs per topic, in order, without
header stamps (they are the node's sim-time clock at publication: ordered, but which clock
tick a message saw is up to the scheduler).  Diagnostics are published on a timer of the
node's (sim-time) clock, so their number and counters depend on when the ticks fell: the
golden keeps what does not (status name, hardware id, level, the set of keys and the static
values).  Floats compare with :mod:`.golden_compare`'s tolerance.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

from ..paths import BAG_DIR, DEFAULT_MODEL

#: Where recordings of the node live (not scenario bags: the scenario tool does not make them).
RECORDED_DIR = BAG_DIR / "recorded"
SOURCE = "trip_mixed"
NAME = "trip_mixed_node"
GOLDEN_FORMAT = "wbt_ros node outputs v1"
#: The diagnostics ``clock`` value of a sim-time node that has no /clock yet (node/output_path.py).
NO_CLOCK_LABEL = "sim time: no /clock received"
#: Diagnostic values that do not depend on when the node's timer fired.
STATIC_DIAGNOSTICS = ("model_fingerprint", "objective", "yield_cost", "report_sd_bins", "typed_interface")


def golden_path(bag: Path) -> Path:
    return bag.with_name(bag.name + ".outputs.json")


def _plain(topic: str, value: Any) -> Any:
    """A recorded output as JSON values (msg_adapters' readers: the node's own layouts)."""
    from msg_adapters import outputs as out
    from msg_adapters import typed

    from .. import contract

    rel = topic.lstrip("/")
    if rel == contract.RECOMMENDED_ACTION:
        return ("unyield", "yield")[out.action_from_message(value)]
    if rel == contract.EXPECTED_UTILITY:
        return [float(x) for x in out.expected_utility_from_message(value)]
    if rel == contract.SUMMARY:
        return out.summary_from_message(value)
    if rel == contract.BELIEF:
        return {k: [float(x) for x in v] for k, v in out.belief_from_message(value).items()}
    if rel == contract.RECOMMENDATION:
        d = typed.recommendation_from_message(value)
    elif rel == contract.BELIEF_STATE:
        d = typed.belief_state_from_message(value)
    elif rel == contract.QUERY:  # a node with query_costs set (the committed recording's is off)
        from msg_adapters.query import query_from_message

        d = query_from_message(value)
    else:
        raise ValueError(f"{topic}: not an output of the node")
    d.pop("stamp_ns")
    return d


def diagnostics_summary(statuses: list[dict[str, Any]]) -> dict[str, Any]:
    """What the node's statuses say independently of when they were sent."""
    first = statuses[0]
    return {
        "name": first["name"],
        "hardware_id": first.get("hardware_id", ""),
        "levels": sorted({s["level"] for s in statuses}),
        "keys": sorted(first["values"]),
        "static_values": {k: first["values"][k] for k in STATIC_DIAGNOSTICS if k in first["values"]},
    }


def recorded_outputs(bag_path: str | os.PathLike) -> dict[str, Any]:
    """The golden document of a recorded bag: the outputs the node published in answer to the
    bag's input messages, decoded, per topic, in log-time order."""
    from msg_adapters.diagnostics import status_from_message
    from msg_adapters.inputs import input_topic_of

    from .. import contract
    from .mcap_io import read_bag

    bag = read_bag(bag_path)
    outputs = {contract.RECOMMENDED_ACTION, contract.EXPECTED_UTILITY, contract.SUMMARY, contract.BELIEF}
    outputs |= {contract.RECOMMENDATION, contract.BELIEF_STATE, contract.QUERY}
    first_input = min((m.log_time for m in bag.messages if input_topic_of(m.topic)), default=0)
    topics: dict[str, list[Any]] = {}
    statuses = []
    for m in bag.messages:
        if m.topic.lstrip("/") in outputs:
            if m.log_time < first_input:
                continue  # the latched value the recorder got on joining: depends on when it joined
            topics.setdefault(m.topic, []).append(_plain(m.topic, m.value))
        elif m.topic == contract.DIAGNOSTICS and m.log_time >= first_input:
            # before the first input the node waits for the replay's /clock (WARN "no /clock
            # received"): how many such reports there are depends on when the replay started.
            # Log times are the recorder's receive times, which do not order messages of two
            # publishers: a status the node sent before it had a clock can be logged after the
            # first input (seen under load: levels [OK, WARN]), so it is told by its content.
            status = status_from_message(m.value)
            if status["values"].get("clock") != NO_CLOCK_LABEL:
                statuses.append(status)
    return {
        "format": GOLDEN_FORMAT,
        "source": SOURCE,
        "topics": {t: topics[t] for t in sorted(topics)},
        "diagnostics": diagnostics_summary(statuses) if statuses else None,
    }


def golden_text(doc: dict[str, Any]) -> str:
    head = {k: v for k, v in doc.items() if k != "topics"}
    lines = [f" {json.dumps(k)}: {json.dumps(v)}," for k, v in head.items()]
    topics = ",\n".join(
        f"  {json.dumps(t)}: [\n" + ",\n".join("   " + json.dumps(v) for v in values) + "\n  ]"
        for t, values in doc["topics"].items()
    )
    return "{\n" + "\n".join(lines) + '\n "topics": {\n' + topics + "\n }\n}\n"


def _expected_outputs(due: int, changed: int) -> dict[str, int]:
    """Output topic (relative name) -> how many messages the bag's inputs make the node publish."""
    from .. import contract

    want = {t: due for t in (contract.RECOMMENDED_ACTION, contract.EXPECTED_UTILITY, contract.RECOMMENDATION)}
    return want | {t: changed for t in (contract.SUMMARY, contract.BELIEF, contract.BELIEF_STATE)}


def _recorded_all(recorder: Any, due: int, changed: int) -> bool:
    """The recorder has received every output the node published (plus a latched topic's value
    from before the first input)."""
    from .. import contract

    received = {name.lstrip("/"): count for name, count in dict(recorder.received).items()}
    return all(
        received.get(topic, 0) >= count + contract.is_latched(topic)
        for topic, count in _expected_outputs(due, changed).items()
    )


def record_node_outputs(out: Path, source: Path = BAG_DIR / SOURCE, rate: float = 4.0, timeout_s: float = 60.0) -> Path:
    """Run node + recorder + ``--live --clock`` replay of ``source``; return the bag written to ``out``."""
    from .. import contract
    from ..model import load_model
    from .live import LiveReplayError, publish_bag
    from .node_outputs import OutputWatcher
    from .node_process import NodeProcess
    from .recorder import Recorder
    from .replay import read_input_bag, replay_offline
    from .ros_session import ros_session

    if out.exists():
        raise FileExistsError(f"{out}: exists; remove it first (a recording is never overwritten)")
    rows = replay_offline(source, load_model(DEFAULT_MODEL)).rows
    due = sum(r.recommendation_due for r in rows[1:])
    changed = sum(r.belief_changed for r in rows[1:])
    with NodeProcess(DEFAULT_MODEL, extra_params={"use_sim_time": "true"}) as node:
        node.wait_ready(timeout_s)
        recorder = Recorder(out, with_outputs=True)
        result: dict[str, Any] = {}

        def run() -> None:
            try:
                result["recording"] = recorder.run()
            except BaseException as exc:  # handed to the caller below
                result["error"] = exc

        thread = threading.Thread(target=run, name="wbt-recorder")
        thread.start()
        try:
            with ros_session("wbt_output_recording") as session:
                watcher = OutputWatcher(session)
                if not session.spin_until(lambda: recorder.subscribed.is_set() or not thread.is_alive(), timeout_s):
                    raise LiveReplayError(f"the recorder did not subscribe within {timeout_s:g} s")
                if "error" in result:
                    raise result["error"]
                if not watcher.wait_connected(timeout_s):
                    raise LiveReplayError("the watcher did not connect to the node")
                # The latched start-up values must be in the recording before the first input, or
                # recorded_outputs (which drops what came before it) would count them as answers.
                # (the latched topics this node publishes: not wellbeing_trust/query, off here)
                expected = _expected_outputs(0, 0)
                latched = [n for n in recorder.topic_names if n.lstrip("/") in expected and contract.is_latched(n)]
                if not session.spin_until(lambda: all(recorder.received.get(n) for n in latched), timeout_s):
                    raise LiveReplayError(f"the recorder did not get the node's latched values within {timeout_s:g} s")
                publish_bag(read_input_bag(source), rate=rate, wait_s=timeout_s, min_subscribers=2, clock_hz=40.0)
                # everything the node publishes for the bag, after its latched start-up recommendation
                if not watcher.wait_counts(due, changed, timeout_s, 1 + due):
                    raise LiveReplayError(f"the node did not answer every message: {watcher.outputs.counts()}")
                # The watcher has everything; the recorder, another executor on this loaded
                # machine, may be behind: stop it once it has every output too (its latched
                # start-up value on top), not after a fixed time.
                if not session.spin_until(lambda: _recorded_all(recorder, due, changed), timeout_s):
                    raise LiveReplayError(f"the recorder did not get every output within {timeout_s:g} s")
        finally:
            recorder.stop()
            thread.join(timeout_s)
    if "error" in result:
        raise result["error"]
    path = result["recording"].path
    got = {t: len(v) for t, v in recorded_outputs(path)["topics"].items()}
    want = {f"/{t}": count for t, count in _expected_outputs(due, changed).items()}
    if got != want:
        raise LiveReplayError(f"{path}: the recorder missed outputs: recorded {got}, the node published {want}")
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m wbt_ros.bags.output_recording",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=RECORDED_DIR / NAME, help="bag folder to write (must not exist)")
    p.add_argument("--check", action="store_true", help="record into a temporary folder; compare with the golden")
    args = p.parse_args(argv)
    # like `wbt demo`: a domain of its own, on this host only (unless the caller chose)
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 180)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from .golden_compare import values_differ

    if args.check:
        with tempfile.TemporaryDirectory(prefix="wbt-recording-") as tmp:
            doc = recorded_outputs(record_node_outputs(Path(tmp) / NAME))
        want = json.loads(golden_path(args.out).read_text(encoding="utf-8"))
        differ = values_differ(doc, want)
        print("\n".join(differ) if differ else f"recording matches {golden_path(args.out)}")
        return 1 if differ else 0
    bag = record_node_outputs(args.out)
    golden_path(bag).write_text(golden_text(recorded_outputs(bag)), encoding="utf-8")
    print(f"wrote {bag}\nwrote {golden_path(bag)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
