"""Property-based test (hypothesis) of one batch of N inputs against N batches of one (Timeline.insert):
any reordered stream -- late, early within ``max_future_s``, too old, repeated, across trips and
road users, with decision timeouts coming due -- split into any batches, with each input's
arrival clock or the wake-up's, gives the loop's state bit for bit and its per-input rejections
(the checks are test_timeline_batch.run's, after every batch)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("hypothesis", reason="hypothesis (optional group 'test') is not installed")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from node_driver import script  # noqa: E402
from test_timeline_batch import MS, T0, Step, batches, bits, run, text, timeline  # noqa: E402
from wbt_ros.timeline import OutputRequest, StampedEvent  # noqa: E402

SETTINGS = settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 40),
    agents=st.integers(1, 4),
    trips=st.integers(1, 3),
    window_ms=st.sampled_from([0, 20, 100, 250, 1000]),
    timeout_ms=st.sampled_from([0, 30, 80, 200, 10_000]),
    wake_up_clock=st.booleans(),
    data=st.data(),
)
def test_any_reordered_stream_in_any_batches_gives_the_loops_state_bit_for_bit(
    seed, n, agents, trips, window_ms, timeout_ms, wake_up_clock, data
):
    plan = stream_plan(np.random.default_rng(seed), data, n, agents, trips, wake_up_clock)

    def make():
        return timeline(
            reorder_window_s=window_ms / 1000, decision_timeout_s=timeout_ms / 1000, max_agents=2, max_future_s=0.5
        )

    run(plan, make)


def stream_plan(rng, data, n, agents, trips, wake_up_clock, delay_ms=(-400, 900)) -> list[Step]:
    """A reordered stream split into batches, with timers between some (see the first test);
    each input arrives ``delay_ms`` (a range) after its stamp."""
    steps = script(rng, n)
    events = [
        StampedEvent(
            T0 + k * 10 * MS,
            ev,
            trip_id=f"t{k * trips // len(steps)}",
            agent_id=f"bot{int(rng.integers(agents))}",
            producer=f"p{k % 3}",
        )
        for k, (_, _, ev) in enumerate(steps)
    ]
    # arrival = stamp + a delay in [-0.4 s, +0.9 s]: late, on time, early within max_future_s, too old
    delays = data.draw(st.lists(st.integers(*delay_ms), min_size=len(events), max_size=len(events)))
    repeats = data.draw(st.lists(st.integers(0, len(events) - 1), max_size=5))  # sent twice
    arrivals = [(se.stamp_ns + d * MS, k) for k, (se, d) in enumerate(zip(events, delays))]
    arrivals += [(events[k].stamp_ns + delays[k] * MS + 7 * MS, k) for k in repeats]
    items = [(events[k], now) for now, k in sorted(arrivals)]
    sizes = data.draw(st.lists(st.integers(1, 12), min_size=1, max_size=len(items)))
    plan: list[Step] = []
    for step in batches(items, sizes):
        assert isinstance(step, list)
        if wake_up_clock:  # the node stamps a wake-up's inputs with its one clock reading
            step = [(se, step[-1][1]) for se, _ in step]
        plan.append(step)
        if data.draw(st.booleans()):
            plan.append(step[-1][1] + data.draw(st.integers(0, 300)) * MS)  # a timer between wake-ups
    plan.append(items[-1][1] + 20_000 * MS)
    return plan


REQUESTS = st.tuples(st.booleans(), st.booleans(), st.booleans()).map(lambda t: OutputRequest(*t))


@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 40),
    agents=st.integers(1, 4),
    window_ms=st.sampled_from([0, 20, 100, 250]),
    timeout_ms=st.sampled_from([0, 5, 30, 80, 10_000]),  # 5: may fire right after the last input
    wake_up_clock=st.booleans(),
    delay_ms=st.sampled_from([(0, 0), (0, 25), (-400, 900)]),  # in order, a little late, anything
    request=REQUESTS,
    data=st.data(),
)
def test_the_outputs_a_batch_reads_are_those_read_after_it_bit_for_bit(
    seed, n, agents, window_ms, timeout_ms, wake_up_clock, delay_ms, request, data
):
    """``insert_batch(items, request).outputs`` (read by the last input's engine call when it is
    appended at once, else after the batch) against the batch without a request and then
    ``Timeline.outputs`` with the flags its merged outcome says, as the node read them before."""
    plan = stream_plan(np.random.default_rng(seed), data, n, agents, 2, wake_up_clock, delay_ms)

    def make():
        return timeline(
            reorder_window_s=window_ms / 1000, decision_timeout_s=timeout_ms / 1000, max_agents=2, max_future_s=0.5
        )

    asked, after = make(), make()
    for step in plan:
        if isinstance(step, int):
            asked.advance(step)
            after.advance(step)
            continue
        got = asked.insert_batch(step, request).outputs
        outcome = after.insert_batch(step).merged.outcome
        changed, due = outcome.belief_changed, outcome.recommendation_due
        want = None
        if due or (changed and any(request)):
            want = after.outputs(
                due, changed and request.summary, changed and request.marginals, changed and request.others
            )
        assert bits(got) == bits(want)
    assert text(asked) == text(after)
