"""Engine-level events: what happened in an interaction, with no ROS types.

Actions and intentions are indices (0 = unyield, 1 = yield); self-reports are on the
questionnaire's 1..7 Likert scale.  ``msg_adapters`` turns ROS messages into these, the bag
replay turns recorded messages into these, and the study loader turns CSV rows into these.

Each ``__repr__`` is written out, the text the dataclass would generate (``Contributor(who='robot')``):
the timeline's order key holds it (``StampedEvent.key``, once per input), and the generated one
runs through ``dataclasses``' recursion guard (~35 bytecodes more per call).
"""

from __future__ import annotations

from dataclasses import dataclass

CONTRIBUTORS = ("robot", "scooter")


@dataclass(frozen=True, repr=False)
class Contributor:
    """Who acts next.  ``scooter`` opens a decision (a recommendation is due at once)."""

    who: str

    def __repr__(self) -> str:
        return f"{type(self).__qualname__}(who={self.who!r})"


@dataclass(frozen=True, repr=False)
class RobotAction:
    action: int

    def __repr__(self) -> str:
        return f"{type(self).__qualname__}(action={self.action!r})"


@dataclass(frozen=True, repr=False)
class RiderIntention:
    """The rider's preferred scooter action for the open decision."""

    intention: int

    def __repr__(self) -> str:
        return f"{type(self).__qualname__}(intention={self.intention!r})"


@dataclass(frozen=True, repr=False)
class ScooterAction:
    action: int

    def __repr__(self) -> str:
        return f"{type(self).__qualname__}(action={self.action!r})"


@dataclass(frozen=True, repr=False)
class RiderReport:
    """Self-report on 1..7 of well-being and/or trust (None = not reported)."""

    wellbeing: float | None = None
    trust: float | None = None

    def __repr__(self) -> str:
        return f"{type(self).__qualname__}(wellbeing={self.wellbeing!r}, trust={self.trust!r})"


@dataclass(frozen=True, repr=False)
class Reset:
    """New rider or trip: belief back to the prior."""

    def __repr__(self) -> str:
        return f"{type(self).__qualname__}()"


Event = Contributor | RobotAction | RiderIntention | ScooterAction | RiderReport | Reset


@dataclass(frozen=True, repr=False)
class DecisionTimeout:
    """Synthetic: the decision opened at ``opened_ns`` stayed open past ``decision_timeout_s``.

    Created by the timeline (never by a producer), stamped ``opened_ns + timeout``.
    """

    opened_ns: int

    def __repr__(self) -> str:
        return f"{type(self).__qualname__}(opened_ns={self.opened_ns!r})"
