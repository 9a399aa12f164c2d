"""Checkpoints that always restore or quarantine (issue 17, item 5): every malformed file is
moved aside with one line and the belief starts from the prior; a valid one restores exactly.
The random mutations are tests/test_file_properties.py's."""

from __future__ import annotations

import copy
import json
import os

import numpy as np
import pytest

from node_driver import durable_state, script
from wbt_ros.engine import BeliefTracker
from wbt_ros.engine.checkpoint import CHECKPOINT_KIND
from wbt_ros.model import load_model, random_model
from wbt_ros.node.belief_store import BeliefStore
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.timeline import StampedEvent, Timeline

T0 = 1_700_000_000_000_000_000


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def fresh(model) -> Timeline:
    return Timeline(BeliefTracker(model, "tradeoff", 0.3), reorder_window_s=10.0)


def valid_document(model) -> dict:
    """A checkpoint with history in the window, a decision open, two other road users."""
    tl = fresh(model)
    steps = script(np.random.default_rng(7), 6)
    for k, (_, _, event) in enumerate(steps):
        agent = ("bike", "walker")[k % 2]
        tl.insert(StampedEvent(T0 + k * 10_000_000, event, "trip1", agent, "p"), T0 + k * 10_000_000)
    assert tl.entries and tl.tracker.others, "the document must exercise history and agents"
    return {"kind": CHECKPOINT_KIND, "schema_version": 1, **tl.state_dict()}


@pytest.fixture(scope="module")
def document(model):
    return valid_document(model)


def restore(model, tmp_path, doc=None, text=None) -> tuple[BeliefStore, Timeline, str]:
    path = tmp_path / "belief.json"
    if text is None:
        text = json.dumps(doc, allow_nan=True)
    path.write_text(text)
    store = BeliefStore(path)
    tl, line = store.restore(lambda: fresh(model))
    return store, tl, line


def assert_quarantined(model, tmp_path, store, tl, line, *words):
    assert "\n" not in line and len(line) < 600, line
    assert store.quarantined_to is not None and store.quarantined_to.exists(), line
    assert "started from the prior" in line and all(w in line for w in words), line
    prior = fresh(model)
    assert np.array_equal(tl.tracker.belief.wt, prior.tracker.belief.wt)
    assert tl.entries == [] and tl.tracker.events_processed == 0 and tl.duplicates == 0
    assert tl.horizon_ns is None and tl.latest_stamp_ns == 0
    assert durable_state(tmp_path / "belief.json", model)["events_processed"] == 0  # the prior, rewritten


def test_a_valid_checkpoint_restores_exactly(model, document, tmp_path):
    store, tl, line = restore(model, tmp_path, document)
    assert store.quarantined_to is None and line.startswith("restored belief"), line
    assert tl.state_dict() == {k: v for k, v in document.items() if k not in ("kind", "schema_version")}


def _set(doc, path, value):
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return doc


MALFORMED = {  # name -> (mutation of a valid document, words the one line must hold)
    "timeline.fold.last_seen is a list": (lambda d: _set(d, ("timeline", "fold", "last_seen"), []), ()),
    "an action 'yes' in the history": (
        lambda d: _set(d, ("timeline", "history", _first(d, "RobotAction", "ScooterAction"), "action"), "yes"),
        ("'yes' is not a valid",),
    ),
    "belief NaN": (lambda d: _set(d, ("wt", 0), float("nan")), ("NaN",)),  # json writes NaN: not JSON
    "belief entry as text": (lambda d: _set(d, ("timeline", "base", "wt", 0), "0.1"), ("timeline.base.wt",)),
    "belief not normalised": (lambda d: _set(d, ("wo", 0), d["wo"][0] + 0.5), ("wo", "sums to")),
    "a foreign model's fingerprint": (lambda d: _set(d, ("model_fingerprint",), "0" * 64), ("another model",)),
    "negative events_processed": (lambda d: _set(d, ("events_processed",), -3), ("events_processed",)),
    "negative counter in the timeline": (lambda d: _set(d, ("timeline", "duplicates"), -1), ("duplicates",)),
    "top-level state the history does not give": (
        lambda d: _set(d, ("events_processed",), d["events_processed"] + 1),
        ("inconsistent",),
    ),
    "a boolean count": (lambda d: _set(d, ("timeline", "base", "events_processed"), True), ("events_processed",)),
    "history is a mapping": (lambda d: _set(d, ("timeline", "history"), {}), ("history",)),
    "other road user's wO of the wrong length": (lambda d: _set(d, ("others", "bike"), [1.0]), ("others",)),
}


def _first(doc, *kinds) -> int:
    return next(i for i, e in enumerate(doc["timeline"]["history"]) if e["kind"] in kinds)


@pytest.mark.parametrize("name", list(MALFORMED))
def test_each_malformed_checkpoint_is_quarantined_with_one_line(name, model, document, tmp_path):
    mutate, words = MALFORMED[name]
    doc = mutate(copy.deepcopy(document))
    store, tl, line = restore(model, tmp_path, doc)
    assert_quarantined(model, tmp_path, store, tl, line, *words)


def test_a_report_w9_in_the_history_is_refused(model, document, tmp_path):
    doc = copy.deepcopy(document)
    last = doc["timeline"]["history"][-1]
    report = {k: last[k] for k in ("trip_id", "agent_id", "producer", "source")}
    doc["timeline"]["history"].append(
        {"stamp_ns": last["stamp_ns"] + 1, "kind": "RiderReport", **report, "wellbeing": 9.0, "trust": None}
    )
    store, tl, line = restore(model, tmp_path, doc)
    assert_quarantined(model, tmp_path, store, tl, line, "wellbeing", "9.0")


@pytest.mark.parametrize("depth", [100, 100_000])
def test_deeply_nested_json_is_quarantined_not_a_recursion_crash(depth, model, tmp_path):
    store, tl, line = restore(model, tmp_path, text="[" * depth + "]" * depth)
    assert_quarantined(model, tmp_path, store, tl, line)


def test_an_infinite_belief_entry_is_quarantined(model, document, tmp_path):
    text = json.dumps(document).replace(json.dumps(document["wo"][0]), "1e400", 1)  # parses as inf
    store, tl, line = restore(model, tmp_path, text=text)
    assert_quarantined(model, tmp_path, store, tl, line, "finite")


def test_a_checkpoint_of_another_model_is_quarantined(tmp_path, model):
    other = random_model(np.random.default_rng(3))
    store, tl, line = restore(model, tmp_path, valid_document(other))
    assert_quarantined(model, tmp_path, store, tl, line, "another model")


def test_a_fifo_swapped_in_as_the_checkpoint_is_neither_read_nor_moved(model, tmp_path):
    path = tmp_path / "belief.json"
    os.mkfifo(path)
    store = BeliefStore(path)
    tl, line = store.restore(lambda: fresh(model))  # never opens it for a blocking read: no writer ever comes
    assert "FIFO" in line and "checkpoints disabled" in line and "\n" not in line
    assert path.exists() and not store.enabled and store.quarantined_to is None
