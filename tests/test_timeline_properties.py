"""Property-based tests (hypothesis) of the time-ordered engine and the typed adapter:

* any arrival order within the reorder window -- late, and early within ``max_future_s`` --
  gives the in-order belief bit for bit;
* any InteractionEvent (any field values, any stamps) never raises anything but a rejection,
  never leaves the state outside its bounds, and what is left always checkpoints and restores.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("hypothesis", reason="hypothesis (optional group 'test') is not installed")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from msg_adapters import typed  # noqa: E402
from node_driver import script  # noqa: E402
from test_timeline import state as timeline_state  # noqa: E402
from wbt_ros.engine import BeliefTracker  # noqa: E402
from wbt_ros.engine.text_bounds import MAX_ID_CHARS  # noqa: E402
from wbt_ros.engine.tracker import EventRejected  # noqa: E402
from wbt_ros.model import load_model  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL  # noqa: E402
from wbt_ros.timeline import (  # noqa: E402  # noqa: E402
    ENDED_TRIPS_KEPT,
    MAX_HISTORY_ENTRIES,
    MAX_SCHEDULED_ENTRIES,
    RECENT_EVICTIONS_KEPT,
    StampedEvent,
    Timeline,
)

S = 1_000_000_000
T0 = 1_735_689_600 * S
MODEL = load_model(DEFAULT_MODEL)
SETTINGS = settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


def timeline(**kw) -> Timeline:
    return Timeline(BeliefTracker(MODEL, "tradeoff", 0.3), **kw)


def state(tl: Timeline) -> tuple:
    """test_timeline's exact state, and how many road users were evicted."""
    return (*timeline_state(tl), tl.fold.evictions)


@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 30),
    agents=st.integers(1, 4),
    trip_change=st.booleans(),
    data=st.data(),
)
def test_any_arrival_order_within_the_window_gives_the_in_order_belief_bit_for_bit(seed, n, agents, trip_change, data):
    rng = np.random.default_rng(seed)
    steps = script(rng, n)
    cut = len(steps) // 2 if trip_change else len(steps)
    events = [
        StampedEvent(
            T0 + k * 10_000_000,
            ev,
            trip_id="a" if k < cut else "b",
            agent_id=f"bot{int(rng.integers(agents))}",
            producer=f"p{k % 3}",
        )
        for k, (_, _, ev) in enumerate(steps)
    ]
    kw = dict(reorder_window_s=1.0, max_future_s=0.5, max_agents=2)
    in_order, shuffled = timeline(**kw), timeline(**kw)
    for se in events:
        in_order.insert(se, se.stamp_ns)
    # arrival = stamp + a delay in [-0.4 s, +0.9 s]: late within the window, or early within max_future_s
    delays = data.draw(st.lists(st.integers(-400_000_000, 900_000_000), min_size=len(events), max_size=len(events)))
    for now, k in sorted((se.stamp_ns + d, k) for k, (se, d) in enumerate(zip(events, delays))):
        shuffled.insert(events[k], now)
    end = events[-1].stamp_ns + S
    in_order.advance(end)
    shuffled.advance(end)
    assert state(shuffled) == state(in_order)
    assert shuffled.latest_stamp_ns == in_order.latest_stamp_ns


ID_TEXT = st.one_of(
    st.sampled_from(["", "bot1", "ped2", "trip-1", "trip-2", "hmi"]),
    st.sampled_from(["", "bot1", "ped2", "cyc3", "hmi", "planner"]),
    st.text(max_size=80),
    st.text(alphabet="ab", min_size=MAX_ID_CHARS - 1, max_size=MAX_ID_CHARS + 2),
)
STAMP_SEC = st.one_of(st.integers(-(2**31), 2**31 - 1), st.integers(1_735_689_590, 1_735_689_610))
NANOSEC = st.one_of(st.integers(0, 2**32 - 1), st.integers(0, 999_999_999))
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, 1.0, 4.0, 7.0, 7.5]))
MESSAGE = st.fixed_dictionaries(
    {
        "sec": STAMP_SEC,
        "nanosec": NANOSEC,
        "trip_id": st.one_of(st.just(""), st.just(""), ID_TEXT),
        "other_id": ID_TEXT,
        "producer": ID_TEXT,
        "kind": st.one_of(st.integers(1, 5), st.integers(1, 5), st.integers(0, 255)),
        "contributor": st.one_of(st.integers(0, 1), st.integers(0, 1), st.integers(0, 255)),
        "action": st.one_of(st.integers(0, 1), st.integers(0, 1), st.integers(0, 255)),
        "wellbeing": FLOATS,
        "trust": FLOATS,
    }
)


class _Obj:
    """A message as decoded from a bag (duck-typed, no generated code needed)."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _message(fields: dict):
    stamp = _Obj(sec=fields["sec"], nanosec=fields["nanosec"])
    rest = {k: v for k, v in fields.items() if k not in ("sec", "nanosec")}
    return _Obj(header=_Obj(stamp=stamp, frame_id=""), **rest)


def assert_within_bounds(tl: Timeline, latest_now: int) -> None:
    tr = tl.tracker
    assert len(tl.entries) <= MAX_HISTORY_ENTRIES and len(tl.scheduled) <= MAX_SCHEDULED_ENTRIES
    assert len(tr.others) + (tr.agent is not None) <= tl.max_agents
    assert len(tl.fold.last_seen) <= tl.max_agents
    assert len(tl.fold.ended_trips) <= ENDED_TRIPS_KEPT and len(tl.fold.recent_evictions) <= RECENT_EVICTIONS_KEPT
    assert tl.latest_stamp_ns <= latest_now
    for vec in (tr.belief.wt, tr.belief.wo, *tr.others.values()):
        assert np.isfinite(vec).all() and (vec >= 0).all() and abs(vec.sum() - 1) < 1e-9
    for name in [tr.agent or "", tl.trip_id, *tr.others, *tl.fold.ended_trips]:
        assert len(name) <= MAX_ID_CHARS


@SETTINGS
@given(
    messages=st.lists(
        st.tuples(MESSAGE, st.integers(-S, S // 2), st.one_of(st.none(), st.integers(-2 * S, 2 * S))), max_size=25
    )
)
def test_random_interaction_events_never_raise_and_never_leave_state_outside_its_bounds(messages):
    tl = timeline(reorder_window_s=0.25, max_future_s=0.5, max_agents=3)
    now = T0
    for fields, step, lead in messages:
        now = max(now, now + step)  # the clock never goes back
        if lead is not None:  # most stamps near the clock: late, on time, early, too early
            fields = {**fields, "sec": (now + lead) // S, "nanosec": (now + lead) % S}
        try:
            se = typed.stamped_event_from_message(_message(fields))
        except typed.InvalidMessage as exc:
            assert "\n" not in str(exc) and len(str(exc)) < 600
            continue
        try:
            tl.insert(se, now)
        except EventRejected as exc:
            assert "\n" not in str(exc) and len(str(exc)) < 600
        assert_within_bounds(tl, now)
    tl.advance(now + 20 * S)
    assert_within_bounds(tl, now + 20 * S)
    restored = timeline(reorder_window_s=0.25, max_future_s=0.5, max_agents=3)
    restored.load_state(json.loads(json.dumps(tl.state_dict())), now_ns=now + 20 * S)
    assert state(restored) == state(tl)
