"""What the node rejected during a live replay: its ``/diagnostics`` count and its WARN lines.

``wbt replay --live`` must not exit 0 when the node refused some of the replayed inputs (at
``--rate 2`` without ``--clock`` six of ten typed events were once rejected as too new, silently).
The node counts every rejection in its ``/diagnostics`` value ``inputs_rejected`` (exact, even
when its WARN lines are throttled) and logs each one, throttled per topic, on ``/rosout`` as
``<topic>: rejected <reason>; belief unchanged``.  :class:`RejectionWatch` reads the count
before the first message and after the node has handled the last one (the difference is the
number rejected), and keeps the reasons the node logged in between (at most
:data:`MAX_REASONS`, each as the node wrote it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from rclpy.qos import QoSProfile

from msg_adapters.diagnostics import status_from_message

from .. import contract
from ..ros_session import RosSession

#: Reasons kept for the summary line (the count is exact regardless).
MAX_REASONS = 20
#: How a rejection line of the node reads (``input_path.InputPath._reject``).
REJECTED_MARK = ": rejected "


@dataclass
class Rejections:
    """``count`` inputs rejected during the replay; ``reasons`` as the node logged them."""

    count: int
    reasons: list[str] = field(default_factory=list)
    known: bool = True  # False: the node's /diagnostics never arrived, so the count is unknown


class RejectionWatch:
    """Follows one node's ``/diagnostics`` status and its rejection lines on ``/rosout``."""

    def __init__(self, session: RosSession, namespace: str | None):
        self.session = session
        self.fqn = contract.node_path(namespace)
        self.logger_name = self.fqn.strip("/").replace("/", ".")
        self.statuses: list[dict] = []
        self.reasons: list[str] = []
        self._subs = [
            session.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics, 10),
            session.node.create_subscription(Log, "/rosout", self._on_log, QoSProfile(depth=100)),
        ]
        self.baseline: int | None = None

    def _on_diagnostics(self, msg) -> None:
        if msg.status and msg.status[0].hardware_id == self.fqn:
            self.statuses.append(status_from_message(msg)["values"])

    def _on_log(self, msg) -> None:
        if msg.name == self.logger_name and REJECTED_MARK in msg.msg and len(self.reasons) < MAX_REASONS:
            self.reasons.append(msg.msg.removesuffix("; belief unchanged"))

    def start(self, timeout_s: float) -> bool:
        """Read the count before replaying (the node's next status); False if none came."""
        self.statuses.clear()
        if not self.session.spin_until(lambda: bool(self.statuses), timeout_s):
            return False
        self.baseline = _count(self.statuses[-1])
        self.reasons.clear()
        return True

    def finish(self, timeout_s: float) -> Rejections:
        """After the node has handled every message: the rejections since :meth:`start`.

        Waits for a status sent after this call with nothing held or scheduled (an input held
        in the reorder window, or waiting for its stamp, may still be rejected later).
        """
        if self.baseline is None:
            return Rejections(0, [], known=False)
        seen = len(self.statuses)

        def settled() -> bool:
            return len(self.statuses) > seen and _settled(self.statuses[-1])

        if not self.session.spin_until(settled, timeout_s) and len(self.statuses) <= seen:
            return Rejections(0, list(self.reasons), known=False)
        self.session.spin_for(0.1)  # the last WARN lines on /rosout
        return Rejections(max(0, _count(self.statuses[-1]) - self.baseline), list(self.reasons))

    def close(self) -> None:
        for sub in self._subs:
            self.session.node.destroy_subscription(sub)


def _count(values: dict) -> int:
    try:
        return int(values.get("inputs_rejected", "0"))
    except ValueError:
        return 0


def _settled(values: dict) -> bool:
    return values.get("inputs_held", "0") == "0" and values.get("inputs_scheduled", "0") == "0"


def summary_lines(rejections: Rejections, sent: int) -> list[str]:
    """The lines ``wbt replay --live`` prints about rejections (empty when there were none)."""
    if not rejections.known:
        return [
            "wbt replay: warning: no /diagnostics status from the node after the replay; "
            "cannot tell whether it rejected any message"
        ]
    if not rejections.count:
        return []
    lines = [f"wbt replay: error: the node rejected {rejections.count} of {sent} replayed message(s):"]
    lines += [f"  {reason}" for reason in rejections.reasons]
    if len(rejections.reasons) < rejections.count:
        lines.append(
            f"  ({rejections.count - len(rejections.reasons)} more not shown: the node throttles its "
            "warnings, warn_throttle_s; its /diagnostics counts them all)"
        )
    return lines
