"""One batch of N inputs (wbt_ros/timeline/insertion.py) against N batches of one (Timeline.insert),
rule by rule: the same final state bit for bit, the same per-input rejections and commits (and
the same ``Committed`` records), fewer re-applications.

Each case drives two timelines with the same calls: one inserts every input alone, the other
inserts each wake-up's inputs with one ``insert_batch``; after every batch both must agree on
``state_dict()``, the tracker's belief and recommendation, the counters, and per input on what
the module docstring says is exact.  The random version is tests/test_timeline_batch_properties.py.
"""

from __future__ import annotations

import dataclasses
import json
import random
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import pytest

from node_driver import script
from wbt_ros.engine import BeliefTracker, Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.engine.belief import Belief
from wbt_ros.engine.tracker import EventRejected
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.timeline import (
    MAX_BATCH_INPUTS,
    MAX_HISTORY_ENTRIES,
    MAX_SCHEDULED_ENTRIES,
    BatchResult,
    InsertResult,
    OutputRequest,
    StampedEvent,
    Timeline,
)
from wbt_ros.timeline.fold_path import recommendation_signature

S = 1_000_000_000
MS = 1_000_000
T0 = 1_735_689_600 * S
MODEL = load_model(DEFAULT_MODEL)
#: InsertResult fields the batch reports exactly as the loop does, input by input.
EXACT_FIELDS = ("duplicate", "scheduled", "reordered", "timeouts", "rejected_restored")

Item = tuple[StampedEvent, int]
Step = list[Item] | int  # a batch, or a call of advance(now_ns) between batches


def timeline(**kw) -> Timeline:
    kw.setdefault("reorder_window_s", 0.25)
    return Timeline(BeliefTracker(MODEL, "tradeoff", 0.3), **kw)


def text(tl: Timeline) -> str:
    return json.dumps(tl.state_dict(), sort_keys=True)  # floats by repr: equal text = equal bits


def signature(tl: Timeline) -> tuple:
    return (tl.tracker.belief.wt.tobytes(), tl.tracker.belief.wo.tobytes(), recommendation_signature(tl.history))


def loop_insert(tl: Timeline, items: Iterable[Item]) -> list[InsertResult | EventRejected]:
    out: list[InsertResult | EventRejected] = []
    for se, now_ns in items:
        try:
            out.append(tl.insert(se, now_ns))
        except EventRejected as exc:
            out.append(exc)
    return out


def assert_same_state(loop: Timeline, batch: Timeline) -> None:
    assert text(batch) == text(loop)
    assert batch.tracker.belief.wt.tobytes() == loop.tracker.belief.wt.tobytes()
    assert batch.tracker.belief.wo.tobytes() == loop.tracker.belief.wo.tobytes()
    for name in ("duplicates", "reorders", "too_old", "too_new", "horizon_ns", "latest_stamp_ns", "pending"):
        assert getattr(batch, name) == getattr(loop, name), name
    assert [e.key for e in batch.entries] == [e.key for e in loop.entries]
    assert [e.rejection for e in batch.entries] == [e.rejection for e in loop.entries]
    assert [e.key for e in batch.scheduled] == [e.key for e in loop.scheduled]
    a, b = loop.tracker.recommend(), batch.tracker.recommend()
    assert (b.action, b.intention_known, b.expected_utility.tobytes()) == (
        a.action,
        a.intention_known,
        a.expected_utility.tobytes(),
    )


def assert_same_items(loop_items: list, result: BatchResult) -> None:
    assert len(result.items) == len(loop_items)
    for k, (a, b) in enumerate(zip(loop_items, result.items)):
        if isinstance(a, EventRejected):
            assert type(b) is type(a) and str(b) == str(a), f"input {k}"
            continue
        assert isinstance(b, InsertResult), f"input {k}: {b}"
        for name in EXACT_FIELDS:
            assert getattr(b, name) == getattr(a, name), f"input {k}: {name}"
        assert [(se.key(), why) for se, why in b.rejected] == [(se.key(), why) for se, why in a.rejected], k
        assert committed(b.committed) == committed(a.committed), f"input {k}: committed"
    parts = [a for a in loop_items if isinstance(a, InsertResult)]
    merged = result.merged
    assert [(se.key(), why) for se, why in merged.rejected] == [(se.key(), w) for a in parts for se, w in a.rejected]
    assert merged.timeouts == sum(a.timeouts for a in parts)
    assert merged.rejected_restored == sum(a.rejected_restored for a in parts)
    assert merged.reordered == any(a.reordered for a in parts)
    assert committed(merged.committed) == [c for a in parts for c in committed(a.committed)]


def committed(records: tuple) -> list[tuple]:
    """What the rider layer reads of each committed entry: the event, its trip, rider and model."""
    return [(c.event.key(), c.fold.trip_id, c.fold.rider_id, c.fold.decisions, c.compiled.fingerprint) for c in records]


@dataclass
class Work:
    applied: list[int]  # entries applied by the loop, by the batch
    loop_items: list[list]  # the loop's results, batch by batch


def run(
    steps: list[Step], make: Callable[[], Timeline] = timeline, prepare: Callable[[Timeline], None] | None = None
) -> tuple[Timeline, Timeline, list[BatchResult], Work]:
    """Both ways through ``steps``, checked after each; (loop, batch, batch results, work)."""
    loop, batch = make(), make()
    if prepare is not None:
        prepare(loop)
        prepare(batch)
    results, all_loop_items = [], []
    for step in steps:
        if isinstance(step, int):
            loop.advance(step)
            batch.advance(step)
            assert_same_state(loop, batch)
            continue
        before = signature(batch)
        loop_items = loop_insert(loop, step)
        result = batch.insert_batch(step)
        assert_same_state(loop, batch)
        assert_same_items(loop_items, result)
        after, parts = signature(batch), [a for a in loop_items if isinstance(a, InsertResult)]
        if any(a.outcome.belief_changed for a in parts):  # the loop's flags, unless the change was undone
            assert result.merged.outcome.belief_changed or before[:2] == after[:2]
        if any(a.outcome.recommendation_due for a in parts):
            assert result.merged.outcome.recommendation_due or before == after
        results.append(result)
        all_loop_items.append(loop_items)
    return loop, batch, results, Work([loop.applied, batch.applied], all_loop_items)


def batches(items: list[Item], sizes: Iterable[int]) -> list[Step]:
    out, k = [], 0
    for n in sizes:
        if k >= len(items):
            break
        out.append(items[k : k + n])
        k += n
    if k < len(items):
        out.append(items[k:])
    return out


def reordered_stream(
    n: int, seed: int, jitter_ns: int = 50 * MS, spacing_ns: int = MS, agents: int = 1, trips: int = 1
) -> list[Item]:
    """Valid protocol events ``spacing_ns`` apart from three producers, each arriving up to
    ``jitter_ns`` late; (event, arrival) in arrival order."""
    rng = np.random.default_rng(seed)
    steps = script(rng, n)
    items = []
    for k, (_, _, ev) in enumerate(steps):
        stamp = T0 + k * spacing_ns
        trip = f"trip{k * trips // len(steps)}"
        se = StampedEvent(stamp, ev, trip, f"bot{int(rng.integers(agents))}", f"p{k % 3}")
        items.append((se, stamp + int(rng.integers(jitter_ns + 1))))
    items.sort(key=lambda x: (x[1], x[0].stamp_ns))
    return items


def test_an_in_order_stream_is_inserted_with_no_rewind():
    items = [(se, se.stamp_ns) for se, _ in reordered_stream(60, seed=1, jitter_ns=0)]
    _, _, results, work = run(batches(items, [7] * 100))
    assert sum(r.rewinds for r in results) == 0 and work.applied[0] == work.applied[1]
    assert all(r.merged.outcome.recommendation_due for r in results)


def test_a_reordered_stream_rewinds_once_a_batch_and_re_applies_fewer_entries():
    items = reordered_stream(400, seed=2)
    steps = batches(items, [20] * 100)
    _, batch, results, work = run(steps)
    for result in results:  # a batch spans 20 ms of arrivals: no commit reaches its rewind
        assert result.rewinds == (1 if result.merged.reordered else 0)
    assert sum(r.merged.reordered for r in results) > len(results) // 2
    assert work.applied[1] < work.applied[0] / 2, f"batch applied {work.applied[1]} entries, the loop {work.applied[0]}"
    assert batch.reorders > 100


@pytest.mark.parametrize("sizes", [[1] * 10_000, [2, 3, 5, 7], [50], [MAX_BATCH_INPUTS]])
def test_any_split_into_batches_gives_the_loops_result(sizes):
    run(batches(reordered_stream(300, seed=3, agents=3, trips=2), sizes * 1000))


def test_a_held_event_that_a_later_input_of_the_batch_makes_fit_is_not_pending_at_the_end():
    action = StampedEvent(T0 + 2 * MS, ScooterAction(1), producer="planner")
    opened = StampedEvent(T0 + MS, Contributor("scooter"), producer="planner")
    stray = StampedEvent(T0 + 3 * MS, RiderIntention(1), producer="hmi")  # no decision open: never fits
    items = [(action, T0 + 2 * MS), (opened, T0 + 3 * MS), (stray, T0 + 4 * MS)]
    loop, _, (result, _), _ = run([items, [(StampedEvent(T0 + S, RobotAction(0), producer="p"), T0 + S)]])
    assert loop.pending == 0 and loop.tracker.events_processed == 2
    held = loop_insert(timeline(), items[:1])[0]
    assert isinstance(held, InsertResult) and "no open decision" in (held.pending or "")
    assert isinstance(result.items[0], InsertResult) and result.items[0].pending is None  # as of the batch's end
    assert isinstance(result.items[2], InsertResult) and "no open decision" in (result.items[2].pending or "")


@pytest.mark.parametrize("action_ms", [990, 1010])
def test_a_decision_timeout_that_fires_between_two_inputs_of_a_batch_fires_there(action_ms):
    """The timeout (1 s) comes due at the third input, itself late; the scooter action, later in
    the batch, is stamped before the timeout (the timeout is then void) or after it (held)."""

    def prepare(tl: Timeline) -> None:
        tl.insert(StampedEvent(T0, Contributor("scooter"), producer="planner"), T0)

    def report(ms: int) -> StampedEvent:
        return StampedEvent(T0 + ms * MS, RiderReport(5.0, 4.0), producer=f"hmi{ms}")

    items = [
        (report(900), T0 + 900 * MS),
        (report(950), T0 + 950 * MS),
        (report(920), T0 + 1020 * MS),
        (StampedEvent(T0 + action_ms * MS, ScooterAction(1), producer="planner"), T0 + 1050 * MS),
        (report(1040), T0 + 1060 * MS),
    ]
    make = lambda: timeline(decision_timeout_s=1.0)  # noqa: E731
    loop, _, (result,), _ = run([items], make, prepare)
    assert [getattr(r, "timeouts", None) for r in result.items] == [0, 0, 1, 0, 0]
    # a rewind for the timeout; the late scooter action's one comes at once (its decision's timeout may be due)
    assert result.rewinds == (2 if action_ms < 1000 else 1)
    void = [e.rejection for e in loop.entries if e.event.producer == "wbt/decision_timeout"]
    held = next(e.rejection for e in loop.entries if isinstance(e.event.event, ScooterAction))
    if action_ms < 1000:
        assert loop.fold.timeouts == 0 and void == ["void: the decision was closed in time"] and held is None
    else:
        assert loop.fold.timeouts == 1 and void == [None] and "no open decision" in (held or "")
    run([items, [(report(1500), T0 + 1500 * MS)]], make, prepare)  # and committed the same


def test_a_timeout_long_due_fires_at_the_first_input_in_both():
    def prepare(tl: Timeline) -> None:
        tl.insert(StampedEvent(T0, Contributor("scooter"), producer="planner"), T0)

    items = reordered_stream(40, seed=5)
    late = [
        (StampedEvent(se.stamp_ns + 3 * S, se.event, "", se.agent_id, se.producer), now + 3 * S) for se, now in items
    ]
    run(batches(late, [9] * 10), lambda: timeline(decision_timeout_s=2.0), prepare)


def test_scheduled_events_come_due_in_place_inside_a_batch_and_duplicates_of_them_are_counted():
    report = StampedEvent(T0 + 100 * MS, RiderReport(6.0, None), producer="hmi")
    robot = StampedEvent(T0 + 120 * MS, Contributor("robot"), producer="planner")
    act = StampedEvent(T0 + 130 * MS, RobotAction(1), producer="planner")
    items = [(report, T0), (report, T0 + 10 * MS), (robot, T0 + 120 * MS), (act, T0 + 130 * MS)]
    loop, _, (result,), _ = run([items])
    assert [getattr(r, "scheduled", None) for r in result.items] == [True, False, False, False]
    assert result.items[1].duplicate and loop.duplicates == 1  # type: ignore[union-attr]
    assert result.items[2].reordered  # type: ignore[union-attr]  # the report came due before it


def test_the_bound_on_events_waiting_ahead_of_the_clock_rejects_at_the_same_input():
    ahead = [(StampedEvent(T0 + S // 10 + k, RiderReport(4.0, 4.0), producer="p"), T0) for k in range(1100)]
    loop, batch, results, _ = run(batches(ahead, [MAX_BATCH_INPUTS] * 3))
    assert len(batch.scheduled) == MAX_SCHEDULED_ENTRIES
    rejected = [r for res in results for r in res.items if isinstance(r, EventRejected)]
    assert len(rejected) == 1100 - MAX_SCHEDULED_ENTRIES and "already waiting" in str(rejected[0])


def test_a_full_history_commits_early_at_the_same_inputs_and_rejects_the_same_late_events():
    rng = random.Random(6)
    n = MAX_HISTORY_ENTRIES + 700
    events = [StampedEvent(T0 + k * MS, RiderReport(float(1 + k % 7), None), producer=f"p{k % 3}") for k in range(n)]
    order = list(range(n))
    for k in range(0, n - 30, 97):  # a few local reorders
        block = order[k : k + 30]
        rng.shuffle(block)
        order[k : k + 30] = block
    items = [(events[k], T0 + n * MS) for k in order]  # the clock stands still: only the bound commits
    items.insert(4500, (StampedEvent(T0 + 5 * MS, RiderReport(2.0, 2.0), producer="late"), T0 + n * MS))
    loop, _, results, _ = run(batches(items, [MAX_BATCH_INPUTS] * 20), lambda: timeline(reorder_window_s=1000.0))
    assert len(loop.entries) == MAX_HISTORY_ENTRIES
    too_old = [str(r) for res in results for r in res.items if isinstance(r, EventRejected)]
    assert too_old and all("committed early" in why for why in too_old)


def test_a_commit_that_reaches_the_inputs_put_off_re_applies_each_entry_once():
    """Arrivals spanning 300 ms in one batch with a 50 ms window: the horizon passes the late
    input's place while the batch goes on."""
    items = reordered_stream(120, seed=7, jitter_ns=30 * MS, spacing_ns=3 * MS)
    _, _, results, _ = run([items[:MAX_BATCH_INPUTS]], lambda: timeline(reorder_window_s=0.05))
    (result,) = results
    assert result.rewinds >= 2 and result.reapplied <= len(items)


def test_trip_changes_and_stragglers_of_an_ended_trip_match_the_loop():
    items = reordered_stream(200, seed=8, trips=4)
    loop, _, _, _ = run(batches(items, [13] * 100))
    assert loop.fold.trips == 4 and loop.trip_id == "trip3"
    straggler = [(StampedEvent(T0 + 10**10, RobotAction(1), "trip0", producer="x"), T0 + 10**10)]
    _, _, (_, res), _ = run([items, straggler])
    assert "already ended" in (res.items[0].pending or "")  # type: ignore[union-attr]


def test_evictions_of_road_users_match_the_loop():
    items = reordered_stream(300, seed=9, agents=5)
    loop, batch, results, work = run(batches(items, [17] * 100), lambda: timeline(max_agents=2))
    assert loop.fold.evictions > 10 and batch.history.reported_evictions == loop.history.reported_evictions
    # the agent tables' journals are forgotten at the same commits: as short as the loop's
    assert len(batch.tracker.others._journal) == len(loop.tracker.others._journal)
    assert len(batch.fold.last_seen._journal) == len(loop.fold.last_seen._journal)
    for result, loop_items in zip(results, work.loop_items):  # each rise the loop saw, or the batch's net one
        in_loop = sum(a.evictions for a in loop_items if isinstance(a, InsertResult))
        assert result.merged.evictions <= in_loop
        if result.rewinds == 0:
            assert result.merged.evictions == in_loop


def test_restored_history_and_rejections_of_restored_entries_are_reported_the_same():
    source = timeline()
    for se, now in reordered_stream(80, seed=10)[:60]:
        try:
            source.insert(se, now)
        except EventRejected:
            pass
    source.insert(StampedEvent(T0 + 70 * MS, RiderIntention(1), producer="hmi"), T0 + 70 * MS)  # held
    source.insert(StampedEvent(T0 + 400 * MS, RiderReport(3.0, 3.0), producer="hmi"), T0 + 200 * MS)  # ahead
    doc = json.loads(json.dumps(source.state_dict()))
    later = [(se, now + 200 * MS) for se, now in reordered_stream(80, seed=11)]
    later = [(StampedEvent(se.stamp_ns + 300 * MS, se.event, "", se.agent_id, se.producer), now) for se, now in later]
    _, _, results, _ = run(batches(later, [25] * 10), prepare=lambda tl: tl.load_state(doc))
    assert sum(r.merged.rejected_restored for r in results) >= 1


def test_more_than_the_bound_is_refused_and_changes_nothing():
    tl = timeline()
    before = text(tl)
    too_many = [
        (StampedEvent(T0 + k, RiderReport(4.0, 4.0), producer="p"), T0 + k) for k in range(MAX_BATCH_INPUTS + 1)
    ]
    with pytest.raises(ValueError, match=f"at most {MAX_BATCH_INPUTS}"):
        tl.insert_batch(too_many)
    assert text(tl) == before
    assert tl.insert_batch([]).items == []
    assert text(tl) == before


@pytest.mark.parametrize("now_ms", [990, 1020])
def test_the_outputs_the_last_input_reads_are_the_batchs_unless_a_timeout_fires_after_it(now_ms):
    """The last input, appended in order, reads the outputs in its engine call; a decision
    timeout (1 s) that fires at its clock, after it, changes the state: they are read again."""

    def prepare(tl: Timeline) -> None:
        tl.insert(StampedEvent(T0, Contributor("scooter"), producer="planner"), T0)

    request = OutputRequest(True, True, True)
    asked, after = timeline(decision_timeout_s=1.0), timeline(decision_timeout_s=1.0)
    prepare(asked)
    prepare(after)
    items = [(StampedEvent(T0 + 900 * MS, RiderReport(5.0, 4.0), producer="hmi"), T0 + now_ms * MS)]
    got = asked.insert_batch(items, request)
    outcome = after.insert_batch(items).merged.outcome
    assert got.merged.timeouts == (now_ms >= 1000) and outcome.belief_changed
    want = after.outputs(outcome.recommendation_due, True, True, True)
    assert got.outputs is not None and bits(got.outputs) == bits(want)


def bits(x):
    """``x`` as comparable values, arrays and floats by their bits (a Belief by its two arrays)."""
    if isinstance(x, np.ndarray):
        return ("array", x.dtype.str, x.shape, x.tobytes())
    if isinstance(x, float):
        return ("float", x.hex())
    if isinstance(x, (list, tuple)):
        return (type(x).__name__, tuple(bits(v) for v in x))
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return (type(x).__name__, tuple(bits(getattr(x, f.name)) for f in dataclasses.fields(x)))
    if isinstance(x, Belief):
        return ("Belief", bits(x.wt), bits(x.wo))
    assert x is None or isinstance(x, (bool, int, str, np.generic)), type(x)
    return x


def test_fold_state_copy_carries_every_field():
    """``FoldState.copy`` names its fields one by one (no tuple per copy): a field added to
    ``__slots__`` and not to ``copy`` would be lost on every rewind."""
    from wbt_ros.timeline.fold_state import FoldState

    f = FoldState()
    for k, name in enumerate(FoldState.__slots__):
        setattr(f, name, ("sentinel", k))
    g = f.copy()
    assert g is not f
    assert {name: getattr(g, name) for name in FoldState.__slots__} == {
        name: ("sentinel", k) for k, name in enumerate(FoldState.__slots__)
    }


def test_records_built_without_their_init_equal_the_constructors_and_own_their_lists():
    """``records.bare`` builds the per-input records without ``__init__`` (their defaults read from
    the class): each must equal what its constructor builds, and every field with a mutable
    default (``default_factory``) must be its own, not the class's -- a field added with a list
    default that a builder does not set fails here."""
    from wbt_ros.timeline.records import Entry, new_result
    from wbt_ros.timeline.rewind import PutOff, new_put_off

    def own_factories(record) -> list[str]:
        return [
            f.name
            for f in dataclasses.fields(record)
            if f.default_factory is not dataclasses.MISSING and f.name not in vars(record)
        ]

    for built, made in ((new_result(), InsertResult()), (new_put_off(), PutOff())):
        assert built == made and not own_factories(built)
    tl = timeline()
    batch = tl.insert_batch(
        [
            (StampedEvent(T0 + k * MS, ev), T0 + 10 * MS)
            for k, ev in enumerate([Contributor("robot"), RobotAction(1), Contributor("scooter")])
        ]
    )
    assert not own_factories(batch) and all(not own_factories(r) for r in [batch.merged, *batch.items])
    entries = tl.history.entries
    assert entries and all(isinstance(e, Entry) and not own_factories(e) for e in entries)
