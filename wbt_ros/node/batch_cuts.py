"""Where a wake-up's inputs are cut into batches (``input_path.InputPath.on_wake``).

A wake-up's inputs (in arrival order) go into the timeline as batches, and the outputs are
published once per batch, with the state after it.  A batch is cut before each decision opening
(``contributor: scooter``) and each scooter action (it closes a decision), so the state
published at the end of the batch before a scooter action is the open decision's: a planner
gets a recommendation for every decision opening, as when each input was published on its
own.  A robot contributor does not cut: it publishes nothing, and the state before it is an
intermediate one, coalesced like any other input's (docs/node.md, "Once per wake-up", says why
cutting only after openings was not kept).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

from ..engine.events import SCOOTER, Contributor, ScooterAction


def opens_decision(event: object) -> bool:
    """Whether ``event`` opens a scooter decision (``Contributor("scooter")``; the node's copy of
    the test, beside its use: a call into the engine per input would cross a package boundary,
    ``benchmarks/bench_trace.py``)."""
    return type(event) is Contributor and event.who == SCOOTER


def cuts_batch(event: object) -> bool:
    """Whether a batch is cut before ``event``: a decision opening or a scooter action."""
    return type(event) is ScooterAction or opens_decision(event)


def batches(items: Sequence[Any]) -> Iterator[Sequence[Any]]:
    """``items`` (queued inputs, each a tuple whose first element is the ``StampedEvent``) in
    arrival order, cut before each input :func:`cuts_batch` names (never before the first)."""
    start = 0
    for i in range(1, len(items)):
        if cuts_batch(items[i][0].event):
            yield items[start:i]
            start = i
    if items:
        yield items[start:]
