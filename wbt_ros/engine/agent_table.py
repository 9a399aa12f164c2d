"""A dict of per-road-user state that can be rewound without being copied.

The timeline keeps the state before each event of its reorder window so that a late event
can be put in its place.  Copying per-agent dictionaries (every other road user's P(wO), when
each was last seen) into each of those states made every event cost O(road users tracked):
2x the mean and 2.9x the p99 insert cost at 1,000 tracked against 8.  Instead the table is
changed in place and each change is journaled: :meth:`mark` names a point in time,
:meth:`undo_to` goes back to one (the cost is the number of changes undone, which the refold
pays anyway), :meth:`as_of` gives a copy as it was then (for a checkpoint's base state),
and :meth:`forget_before` drops the journal before the oldest point still needed.

Only ever rewind (a mark newer than the table's current point is refused).

On the rewind path (``engine.event_run``: once per re-applied entry) the table is stamped with
:meth:`put` and its point read as :attr:`point`: the ``__setitem__`` slot of a dict subclass
re-enters the interpreter for its Python body (~0.06 µs more than a method call), and reading an
attribute saves a call per snapshot.
"""

from __future__ import annotations

from typing import Any

_MISSING = object()


class AgentTable(dict):
    """A dict whose ``__setitem__`` and ``pop`` are journaled (other mutators are not used)."""

    __slots__ = ("_journal", "_base", "point")

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._journal: list[tuple[Any, Any]] = []  # (key, value before the change)
        self._base = 0  # absolute index of _journal[0]
        #: The current point in the table's history (:meth:`mark`, as an attribute: read it, never set it).
        self.point = 0

    def __setitem__(self, key: Any, value: Any) -> None:
        self._journal.append((key, dict.get(self, key, _MISSING)))
        self.point += 1
        dict.__setitem__(self, key, value)

    def put(self, key: Any, value: Any) -> None:
        """``self[key] = value`` as a method call (see the module docstring)."""
        self._journal.append((key, dict.get(self, key, _MISSING)))
        self.point += 1
        dict.__setitem__(self, key, value)

    def pop(self, key: Any, *default: Any) -> Any:
        if key in self:
            self._journal.append((key, dict.__getitem__(self, key)))
            self.point += 1
        return dict.pop(self, key, *default)

    def __delitem__(self, key: Any) -> None:
        self.pop(key)

    def __reduce__(self):  # pickled/copied as a plain dict: the journal is the table's own
        return (dict, (dict(self),))

    def mark(self) -> int:
        """The current point in the table's history (``_base + len(_journal)``, kept in :attr:`point`)."""
        return self.point

    def undo_to(self, mark: int) -> None:
        if mark > self.point or mark < self._base:
            raise ValueError(f"cannot rewind the agent table to {mark} (it holds {self._base}..{self.point})")
        if mark == self.point:
            return
        journal = self._journal
        undone = journal[mark - self._base :]
        del journal[mark - self._base :]
        self.point = mark
        for key, before in reversed(undone):
            if before is _MISSING:
                dict.pop(self, key, None)
            else:
                dict.__setitem__(self, key, before)

    def as_of(self, mark: int) -> dict:
        """A plain dict of the table as it was at ``mark`` (the table itself is unchanged)."""
        if mark > self.point or mark < self._base:
            raise ValueError(f"the agent table no longer holds point {mark} ({self._base}..{self.point})")
        out = dict(self)
        for key, before in reversed(self._journal[mark - self._base :]):
            if before is _MISSING:
                out.pop(key, None)
            else:
                out[key] = before
        return out

    def forget_before(self, mark: int) -> None:
        """Drop the journal before ``mark``: no state older than it will be restored."""
        n = mark - self._base
        if n > 0:
            journal = self._journal
            if n > len(journal):
                n = len(journal)
            del journal[:n]
            self._base += n
