"""Engine-level events: what happened in an interaction, with no ROS types.

Actions and intentions are indices (0 = unyield, 1 = yield); self-reports are on the
questionnaire's 1..7 Likert scale.  ``msg_adapters`` turns ROS messages into these, the bag
replay turns recorded messages into these, and the study loader turns CSV rows into these.
"""

from __future__ import annotations

from dataclasses import dataclass

CONTRIBUTORS = ("robot", "scooter")
#: The contributor whose event opens a scooter decision (the timeline counts decisions by it).
SCOOTER = CONTRIBUTORS[1]


@dataclass(frozen=True)
class Contributor:
    """Who acts next.  ``scooter`` opens a decision (a recommendation is due at once)."""

    who: str


@dataclass(frozen=True)
class RobotAction:
    action: int


@dataclass(frozen=True)
class RiderIntention:
    """The rider's preferred scooter action for the open decision."""

    intention: int


@dataclass(frozen=True)
class ScooterAction:
    action: int


@dataclass(frozen=True)
class RiderReport:
    """Self-report on 1..7 of well-being and/or trust (None = not reported)."""

    wellbeing: float | None = None
    trust: float | None = None


@dataclass(frozen=True)
class Reset:
    """New rider or trip: belief back to the prior."""


Event = Contributor | RobotAction | RiderIntention | ScooterAction | RiderReport | Reset


@dataclass(frozen=True)
class DecisionTimeout:
    """Synthetic: the decision opened at ``opened_ns`` stayed open past ``decision_timeout_s``.

    Created by the timeline (never by a producer), stamped ``opened_ns + timeout``.
    """

    opened_ns: int
