"""What a running node knows of the store's forgets (:mod:`.forget_ledger`): the generation it
has seen, the generation at which each trip started, and the riders forgotten since.

Why per trip: a trip that started before its rider was forgotten ran on (and holds) forgotten
data, so its end must not be written, and its evidence must not reach the rider's next trip;
a trip that started after the forget is the rider's new history.  The start generation of a
trip is the one seen at its first :meth:`ForgetWatch.trip_started` (a rewind that re-applies
the start keeps it).  Before :meth:`ForgetWatch.go_live` (a restart re-applying the
checkpoint and the journal) nothing is checked and trips start at generation 0: unknown, so
such a trip is treated as started before every forget (the safe side for privacy; a rider
forgotten long ago whose trip spans a restart loses that trip's update).

ROS-free; the node's executor thread calls it (``node/rider_forgets.py``).
"""

from __future__ import annotations

import sqlite3
from collections import OrderedDict
from collections.abc import Iterable
from typing import Protocol

from .store import RiderStoreError

#: Trip start generations remembered (a trip evicted counts as unknown: started at 0).
MAX_TRIPS = 256
#: Riders remembered as forgotten (with the generation of their forget).
MAX_RIDERS = 1024


class ForgetLedger(Protocol):
    """The reading side of ``store.RiderStore`` the watch needs."""

    def forget_generation(self) -> int: ...

    def forgotten_at(self, rider_id: str) -> int: ...


class ForgetWatch:
    def __init__(self) -> None:
        self.seen = 0  # the store's forget generation at the last check (0 before going live)
        self.live = False
        self._started: OrderedDict[tuple[str, str], int] = OrderedDict()
        self._forgot_at: OrderedDict[str, int] = OrderedDict()

    def go_live(self) -> None:
        """The restart is over: from now on checks run and trips start at the seen generation."""
        self.live = True

    def trip_started(self, rider_id: str, trip_id: str) -> None:
        key = (rider_id, trip_id)
        if key not in self._started:
            self._started[key] = self.seen if self.live else 0
            while len(self._started) > MAX_TRIPS:
                self._started.popitem(last=False)

    def started_at(self, rider_id: str, trip_id: str) -> int:
        """The forget generation the trip started at (0: unknown)."""
        return self._started.get((rider_id, trip_id), 0)

    def is_forgotten(self, rider_id: str, trip_id: str) -> bool:
        """The trip started before a forget of its rider that this node has seen."""
        return self.started_at(rider_id, trip_id) < self._forgot_at.get(rider_id, 0)

    def riders(self) -> set[str]:
        return {r for r, _ in self._started}

    def check(self, ledger: ForgetLedger, held: Iterable[str]) -> list[tuple[str, int]]:
        """Read the store's generation; when it moved, which of the riders ``held`` (those the
        node holds anything of) were forgotten since, as (rider, generation of the forget).
        Nothing while not live or while the store cannot be read (asked again at the next check)."""
        if not self.live:
            return []
        try:
            gen = ledger.forget_generation()
            if gen == self.seen:
                return []
            out = []
            for rider in sorted(set(held) | self.riders()):
                at = ledger.forgotten_at(rider)
                if at > self.seen:
                    out.append((rider, at))
        except (RiderStoreError, sqlite3.Error, ValueError):
            return []
        for rider, at in out:
            self._forgot_at[rider] = at
            self._forgot_at.move_to_end(rider)
            while len(self._forgot_at) > MAX_RIDERS:
                self._forgot_at.popitem(last=False)
        self.seen = gen
        return out
