"""Decision ids the node's recommendations skipped: the promise "a recommendation after every
decision opening" checked where the node keeps it.

The node publishes outputs once per batch (``batch_cuts``), each recommendation carrying the
head's decision id (openings applied so far, in stamp order).  A batch holds at most one opening,
so the ids published rise by one at a time -- unless one batch makes two or more openings apply
for the first time (a late input that lets an earlier opening fit, besides the batch's own): the
decisions in between then never get a recommendation of their own.  :class:`DecisionIds` counts
those ids (``/diagnostics`` ``decision_ids_skipped``, present once not 0); an id going down (a
rewind refusing an opening) and up again is not a skip.  O(1) per recommendation published.
"""

from __future__ import annotations


class DecisionIds:
    """The highest decision id published with a recommendation, and the ids skipped below it."""

    __slots__ = ("highest", "skipped", "last_skipped")

    def __init__(self) -> None:
        self.highest: int | None = None  # None: no recommendation published yet (start-up sets it)
        self.skipped = 0
        self.last_skipped = ""  # the latest run of skipped ids, "17" or "17..18"

    def published(self, decision_id: int) -> None:
        """A recommendation carrying ``decision_id`` is published."""
        highest = self.highest
        if highest is not None and decision_id <= highest:
            return
        if highest is not None and decision_id > highest + 1:
            first, last = highest + 1, decision_id - 1
            self.skipped += last - first + 1
            self.last_skipped = str(first) if first == last else f"{first}..{last}"
        self.highest = decision_id

    def status(self) -> str:
        """``/diagnostics``' value: the count and the latest run (bounded: two integers)."""
        return f"{self.skipped} (last: {self.last_skipped})"
