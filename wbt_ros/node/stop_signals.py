"""How the node process stops on SIGINT/SIGTERM: a flag, then one ordered shutdown.

rclpy's own signal handlers (``SignalHandlerOptions.ALL``) shut the context down from their
signal thread while the main thread may be inside ``EventsExecutor.spin_once``, and then chain
to Python's SIGINT handler, which raises ``KeyboardInterrupt`` wherever the main thread is --
inside a callback the C++ executor is running, or in the ``finally`` that releases the node.
That gave 2 segfaults (exit -11, in ``spin_once``) in about 190 stops under 1,000 msg/s, and a
``KeyboardInterrupt`` traceback with exit status -2 in 7 of 12 Ctrl-C stops of ``ros2 launch``
(which sends a second SIGINT after the terminal's).

So the node process installs none of rclpy's handlers (``rclpy.init(signal_handler_options=NO)``)
and these instead: a signal only sets :attr:`StopSignals.requested` (Python runs the handler in
the main thread between bytecodes, so nothing is interrupted; it touches nothing else: a handler
may run inside any Python code, a lock holder's included).  The spin loop sees it within one
executor timeout (``wbt_ros.node.SPIN_S``, 0.05 s) and ``_run`` releases in one order, on the main thread, with the
context still valid: the executor is shut down and the node removed from it (no callback runs
after), the node destroyed (the journal's queued commit published first), then rclpy shut down.
Every further SIGINT/SIGTERM during that is counted and ignored, and after it (SIG_IGN, through
the interpreter's teardown): the process exits 0 with no traceback.  Past :data:`FORCE_AFTER`
further signals the operator clearly means it: the process exits at once with status 130 (what
the state file holds is what was committed).
"""

from __future__ import annotations

import os
import signal
import sys
from types import FrameType

#: Further signals after the first that are ignored during shutdown; the next one exits at once.
FORCE_AFTER = 5


class StopSignals:
    """The process's SIGINT/SIGTERM handlers while the node runs (see the module docstring)."""

    def __init__(self) -> None:
        self.requested: str | None = None  # the first signal's name
        self.extra = 0  # signals received after the first

    def install(self) -> StopSignals:
        """Replace the SIGINT/SIGTERM handlers for the rest of the process: they stay until it
        exits, so that a signal after the release is swallowed too."""
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested is None:
            self.requested = signal.Signals(signum).name
            return
        self.extra += 1
        if self.extra > FORCE_AFTER:
            sys.stderr.write(f"wbt-node: {self.extra} more stop signals: exiting without a clean shutdown\n")
            sys.stderr.flush()
            os._exit(130)

    def ignore_from_now(self) -> None:
        """SIG_IGN for what is left of the process (the node is released): Python's finalization
        puts SIG_DFL back in place of a Python handler, and a SIGINT during the interpreter's
        teardown then killed the process with status -2 (1 in 12 double-SIGINT stops)."""
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
