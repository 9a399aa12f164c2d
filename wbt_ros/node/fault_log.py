"""Where the node's storage faults are logged: throttled, with how many writes failed meanwhile.

Split out of :mod:`.belief_store`: a fault that lasts (a full disk, a removed directory) is
checked at every executor wake-up, and a line each time would flood the log; one line only
would hide how long it lasted.  :class:`FaultLog` logs the first at once, then at most one per
:data:`FAULT_LOG_S` (with how many failed writes it stands for), and the fault's end once.
:func:`node_log` is the ``log(level, line)`` both the store and the riders component log with.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: Seconds between two log lines about storage faults (one line stands for those between).
FAULT_LOG_S = 5.0


class FaultLog:
    """The throttled log lines of one store's faults; ``log(level, line)`` (``"warning"`` or
    ``"info"``), called from the executor thread."""

    def __init__(self, log: Callable[[str, str], None]):
        self._log = log
        self._fault_logged: str | None = None  # the fault last logged (None: none since the last recovery)
        self._fault_log_at = 0.0
        self._failures_logged = 0  # ``failures`` when the last fault line was logged

    def check(self, fault: str | None, failures: int, path: Path | None) -> None:
        """``fault`` (None: there is none now) and the store's count of failed writes, at one
        wake-up: the first line at once, then at most one per :data:`FAULT_LOG_S` with how many
        writes failed since; its end once (naming ``path``)."""
        now = time.monotonic()
        if fault is None:
            if self._fault_logged is not None:
                self._fault_logged = None
                self._log("info", f"checkpoint: writing {path} again (storage fault over)")
            return
        if self._fault_logged is not None and now - self._fault_log_at < FAULT_LOG_S:
            return  # the fault's text may change (commit, then snapshot): the time throttles
        held = failures - self._failures_logged
        more = f" ({held} failed write(s) since the last such line)" if held and self._fault_logged else ""
        self._fault_logged, self._fault_log_at, self._failures_logged = fault, now, failures
        self._log("warning", f"checkpoint: {fault}{more}")


def node_log(node: Any) -> Callable[[str, str], None]:
    """``log(level, line)`` on ``node``'s logger (``level``: ``"warning"`` or ``"info"``); one
    call site per level, as rclpy's logger refuses a call site whose severity changes."""

    def log(level: str, line: str) -> None:
        if level == "warning":
            node.get_logger().warning(line)
        else:
            node.get_logger().info(line)

    return log
