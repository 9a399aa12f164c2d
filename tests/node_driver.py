"""Drive a decision node and a local engine BeliefTracker with the same inputs and compare.

The expected outputs come from the engine alone (never from the node): for each accepted
input the node must publish a recommendation when ``Outcome.recommendation_due`` and a belief
+ summary when ``Outcome.belief_changed``, with numbers equal to the engine's exactly.
"""

from __future__ import annotations

import numpy as np

from msg_adapters import outputs as out
from wbt_ros import contract as C
from wbt_ros.engine import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction

ACTION, EU, BELIEF, SUMMARY = out.OUTPUT_TOPICS  # the order of Probe.counts()
NAMES = ("unyield", "yield")


def script(rng: np.random.Generator, n_interactions: int) -> list[tuple[str, object, object]]:
    """A valid random input sequence: (topic, message value, engine event)."""
    steps = []
    for _ in range(n_interactions):
        if rng.random() < 0.4:
            if rng.random() < 0.5:
                steps.append((C.CONTRIBUTOR, "robot", Contributor("robot")))
            a = int(rng.integers(2))
            steps.append((C.ROBOT_ACTION, NAMES[a], RobotAction(a)))
        else:
            steps.append((C.CONTRIBUTOR, "scooter", Contributor("scooter")))
            if rng.random() < 0.6:
                i = int(rng.integers(2))
                steps.append((C.RIDER_INTENTION, NAMES[i], RiderIntention(i)))
            a = int(rng.integers(2))
            steps.append((C.SCOOTER_ACTION, NAMES[a], ScooterAction(a)))
        if rng.random() < 0.2:
            w, t = float(rng.integers(0, 8)), float(rng.integers(1, 8))
            steps.append((C.RIDER_REPORT, [w, t], RiderReport(w or None, t)))
    return steps


class Driver:
    """Sends inputs through a Probe and checks every output against ``tracker``."""

    def __init__(self, probe, tracker):
        self.probe, self.tracker = probe, tracker
        self.expected = (0, 0, 0, 0)

    def start(self) -> None:
        """Connected, and the latched recommendation (published before we joined) is there.

        The node's first belief/summary/utilities are volatile and published while discovery
        is still under way, so the probe may have any subset of them; they are the baseline
        once no more arrive (published before matching, they never arrive later)."""
        assert self.probe.connected(), "probe and node did not discover each other"
        counts = self.probe.wait_counts((1, 0, 0, 0))
        assert counts[0] == 1, f"latched recommendation: counts {counts}"
        self.expected = self.probe.settled_counts()
        assert self.expected[0] == 1
        self.check_recommendation()
        if self.expected[2] and self.expected[3]:
            self.check_belief()

    def step(self, topic: str, value, event) -> None:
        outcome = self.tracker.apply(event)
        self.probe.send(topic, value)
        r, b = int(outcome.recommendation_due), int(outcome.belief_changed)
        self.expected = tuple(e + d for e, d in zip(self.expected, (r, r, b, b)))
        counts = self.probe.wait_counts(self.expected)
        assert counts == self.expected, f"after {topic} {value!r}: outputs {counts}, expected {self.expected}"
        if r:
            self.check_recommendation()
        if b:
            self.check_belief()

    def run(self, steps) -> None:
        for topic, value, event in steps:
            self.step(topic, value, event)

    def expect_extra(self, recommendation: int = 0, belief: int = 0) -> None:
        """The node publishes outside an input (reset, parameter change); wait for it."""
        self.expected = tuple(e + d for e, d in zip(self.expected, (recommendation, recommendation, belief, belief)))
        counts = self.probe.wait_counts(self.expected)
        assert counts == self.expected, f"outputs {counts}, expected {self.expected}"

    def check_recommendation(self) -> None:
        rec = self.tracker.recommend()
        assert out.action_from_message(self.probe.last(ACTION)) == rec.action
        if self.expected[1] and self.probe.last(EU) is not None:
            np.testing.assert_array_equal(out.expected_utility_from_message(self.probe.last(EU)), rec.expected_utility)

    def check_belief(self) -> None:
        rows = out.belief_from_message(self.probe.last(BELIEF))
        b = self.tracker.belief
        for name, expected in (("w", b.w), ("t", b.t), ("wO", b.wo)):
            np.testing.assert_array_equal(rows[name], expected, err_msg=name)
        np.testing.assert_array_equal(
            list(out.summary_from_message(self.probe.last(SUMMARY)).values()),
            out.summary_values(self.tracker.summary()),
        )


def durable_state(path, model) -> dict:
    """The state a restart would restore from the node's ``state_file`` (snapshot + journal),
    as ``Timeline.state_dict()`` (read from a copy: the node's own files are left as they are)."""
    import shutil
    import tempfile
    from pathlib import Path

    from wbt_ros.engine import BeliefTracker
    from wbt_ros.node.belief_store import BeliefStore
    from wbt_ros.timeline import Timeline

    path = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        for source in (path, path.with_name(path.name + ".journal")):
            if source.exists():
                shutil.copy(source, Path(tmp) / source.name)
        store = BeliefStore(Path(tmp) / path.name, fsync=False)
        timeline, line = store.restore(
            lambda: Timeline(BeliefTracker(model, "wellbeing", 0.0), reorder_window_s=3600.0)
        )
        store.close()
        assert store.quarantined_to is None and store.last_error is None, line
        return timeline.state_dict()
