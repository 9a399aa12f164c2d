"""What an accepted event did to the tracker: the four :class:`Outcome` values, made once.

Moved out of :mod:`.tracker` (which re-exports every name, so no caller changes): the
tracker's event methods return these, and the timeline's run, fold and rewind code reads,
combines and compares them without needing the tracker's state machine.  The four values are
interned because every applied event returns one (a rewind re-applies many) and a frozen
dataclass costs ~1 µs to build; :data:`OUTCOMES` maps ``(belief_changed, recommendation_due)``
to the interned one.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Outcome:
    """What an accepted event did: ``belief_changed`` and ``recommendation_due``."""

    belief_changed: bool
    recommendation_due: bool


#: The four outcomes, made once (a frozen dataclass costs ~1 µs to build; compare them with ``==``).
NOTHING = Outcome(False, False)
DUE = Outcome(False, True)
CHANGED = Outcome(True, False)
CHANGED_AND_DUE = Outcome(True, True)
OUTCOMES: dict[tuple[bool, bool], Outcome] = {
    (False, False): NOTHING,
    (False, True): DUE,
    (True, False): CHANGED,
    (True, True): CHANGED_AND_DUE,
}
