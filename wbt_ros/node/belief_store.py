"""Where the node's belief survives a crash: a snapshot plus a journal of the calls since it.

Built on :mod:`wbt_ros.durable` (``DurableState`` + ``GroupCommitter`` + ``timeline_log``):
each executor wake-up's timeline calls are journalled with one group commit, on the
committer's thread, *before* the outputs they caused are published (:meth:`BeliefStore.journal`:
one call into ``wbt_ros.durable`` per wake-up, which also queues a snapshot when the journal is
long or old enough, ``snapshot_due``); a snapshot is also written after ``~/reset`` and a model
change.  Restart = snapshot + journal, the same state as the uninterrupted run.  The node's
policy, as before the journal:

* no file at start-up -> start from the prior and snapshot it at once (so an unwritable path
  shows up in /diagnostics at once, not after the first event);
* an old single-file checkpoint at ``state_file`` is migrated: read (and validated) as the
  first snapshot, then rewritten as a snapshot + journal at once;
* corrupt, foreign-model or inconsistent snapshot or journal -> say why (one line), move both
  aside to ``<name>.bad-<UTC time>`` (never overwritten), start from the prior.  *Any*
  failure counts: the read, ``checkpoint_document.validate_checkpoint``,
  ``Timeline.load_state``, ``check_restored`` and the journal's replay may raise whatever a
  hostile file provokes, and a node that crashed on it would crash again at every restart;
* a path that is not a regular file (FIFO, device, directory) is never read nor moved (the
  parameter check refuses it first; one swapped in later disables checkpoints);
* the directory must exist: the node never creates directories (start-up refuses a
  ``state_file`` in a missing directory; a journal removed or replaced later is a failed
  commit);
* one node per state file: the lock beside it (``durable/lock.py``) is taken here, at start-up
  and at a run-time ``state_file`` change; held by another process, :class:`StateFileLocked`
  (one line naming its pid) is raised at start-up and returned as the refusal at run time;
* a journal of another store or model beside the snapshot is moved aside and the snapshot
  restored alone, a snapshot without its journal restored with a warning that records may be
  missing (:attr:`warning`, diagnostics WARN until ``~/reset``); files written before store
  ids restore and are bound at once (said in the restore line);
* a failed commit or a full commit queue is reported (``last_error``, diagnostics ERROR), the
  outputs are published anyway and a snapshot is retried (at most once a second) so the
  journal is whole again -- re-created, with the state after everything, once a removed
  directory is back; the node keeps running on the in-memory belief;
* a directory that cannot be written at start-up: the checkpoint is restored read-only and
  checkpoints are paused ("cannot write", diagnostics WARN), retried once a second;
* every storage fault is logged, at most once per :data:`FAULT_LOG_S` (with how many faults
  the line stands for), and its end is logged once.
"""

from __future__ import annotations

import operator
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..durable import DurableState, GroupCommitter, JournalError, Limits, Recovered
from ..durable.committer import Sends
from ..durable.lock import StateFileLocked
from ..durable.timeline_log import journal_calls, snapshot_document
from ..durable.timeline_log import restore as replay_journal
from ..engine.checkpoint import CheckpointError, one_line
from ..files import regular_file_problem
from ..timeline import StampedEvent, Timeline, check_restored, validate_checkpoint

#: Seconds between snapshot attempts after one failed.
SNAPSHOT_RETRY_S = 1.0
#: Seconds between two log lines about storage faults (one line stands for those between).
FAULT_LOG_S = 5.0

__all__ = ["FAULT_LOG_S", "SNAPSHOT_RETRY_S", "BeliefStore", "StateFileLocked"]


class BeliefStore:
    """``path=None`` disables checkpoints; every method is then a no-op.  ``fsync=False`` only
    for tests that do not test durability.  ``log(level, line)`` (``"warning"``/``"info"``):
    where storage faults are logged (throttled), from the executor thread."""

    def __init__(
        self,
        path: str | Path | None,
        fsync: bool = True,
        limits: Limits | None = None,
        log: Callable[[str, str], None] | None = None,
    ):
        self.path = Path(path) if path else None
        self.restore_warning: str | None = None  # a foreign or missing journal at start-up (until ~/reset)
        self._log = log
        self._fault_logged: str | None = None  # the fault last logged (None: none since the last recovery)
        self._fault_log_at = 0.0
        self._failures_logged = 0  # self.failures when the last fault line was logged
        self.failures = 0  # failed commits and snapshots
        self.quarantined_to: Path | None = None
        self.restored_from: str | None = None
        self.state: DurableState | None = None
        self.committer: GroupCommitter | None = None
        self.refused = 0  # wake-ups whose records the full commit queue did not take
        self.records_submitted = 0
        self.needs_snapshot = False  # the journal misses something (or a reset/model change)
        self._error: str | None = None  # executor-side errors (the committer has its own)
        self._snapshot_in_flight = False
        self._retry_at = 0.0
        self._fsync = fsync
        self._limits = limits

    @property
    def enabled(self) -> bool:
        return self.path is not None

    @property
    def paused(self) -> str | None:
        """Why checkpoints are paused (a directory that could not be written at start-up;
        retried), or None."""
        return None if self.state is None or self.state.read_only is None else self.state.read_only

    @property
    def warning(self) -> str | None:
        """What diagnostics report as WARN: paused checkpoints, or a restore warning."""
        if self.paused:
            return f"cannot write: {self.paused}; checkpoints paused, retried every {SNAPSHOT_RETRY_S:g} s"
        return self.restore_warning

    @property
    def needs_attention(self) -> bool:
        """The start-up line is a warning: something was quarantined, is missing or failed."""
        return bool(self.quarantined_to or self.last_error or self.warning)

    @property
    def last_error(self) -> str | None:
        if self.paused:
            return None  # expected while paused: reported as the WARN above
        if self._error:
            return self._error
        return self.committer.last_error if self.committer is not None else None

    @last_error.setter
    def last_error(self, value: str | None) -> None:
        self._error = value

    @property
    def journal_path(self) -> Path | None:
        return None if self.path is None else self.path.with_name(self.path.name + ".journal")

    # -- start-up -----------------------------------------------------------------------
    def restore(self, new_timeline: Callable[[], Timeline]) -> tuple[Timeline, str]:
        """Load snapshot + journal into a timeline made by ``new_timeline()`` if valid; that
        timeline (or, when the files are bad, a fresh one from ``new_timeline()`` at the prior:
        a half-loaded one is dropped whole, never patched back) and one line saying what happened.

        Never raises for what the files hold."""
        timeline = new_timeline()
        if self.path is None:
            return timeline, "checkpoints disabled (state_file is empty)"
        where = str(self.path)
        self.state = DurableState(
            self.path, self._limits, fsync=self._fsync, model_fingerprint=timeline.tracker.compiled.fingerprint
        )
        try:
            self._refuse_non_regular()
            recovered = self.state.recover()
            self._load(timeline, recovered, where)
        except StateFileLocked:
            self.state.close()
            self.state = None
            raise
        except Exception as exc:  # noqa: BLE001 -- see the module docstring: restore or quarantine
            timeline = new_timeline()
            reason = str(exc) if isinstance(exc, (CheckpointError, ValueError)) else f"{where}: bad checkpoint"
            if not isinstance(exc, (CheckpointError, ValueError)):
                reason += f" ({one_line(exc)})"
            return timeline, self._quarantine(timeline, " ".join(reason.split())[:400])
        if recovered.snapshot is None and not recovered.records:
            return timeline, self._first_snapshot(timeline, f"no checkpoint at {self.path}; started from the prior")
        self.restored_from = str(self.path)
        tr = timeline.tracker
        line = (
            f"restored belief from {self.path} ({recovered.describe()}: {tr.events_processed} interaction "
            f"events, phase {tr.phase}, {len(timeline.entries)} event(s) of history in the reorder window)"
        )
        if recovered.warnings:
            self.restore_warning = "; ".join(recovered.warnings)
            line += "; " + self.restore_warning
        if self.paused:
            self.needs_snapshot = True  # retried by snapshot_if_due until the directory can be written
            return timeline, f"{line}; {self.warning}"
        if recovered.migrated:
            line = self._first_snapshot(timeline, line + "; migrated the single-file checkpoint to snapshot + journal")
        elif recovered.unbound or recovered.warnings:  # bind the files / start a whole journal now
            line = self._first_snapshot(timeline, line)
        return timeline, line

    def _refuse_non_regular(self) -> None:
        for path in (self.path, self.journal_path):
            assert path is not None
            problem = regular_file_problem(path)
            if problem:
                raise OSError(problem)

    def _load(self, timeline: Timeline, recovered: Recovered, where: str) -> None:
        if recovered.snapshot is not None:
            state = validate_checkpoint(recovered.snapshot, timeline.tracker.compiled.fingerprint, where)
            timeline.load_state(state, where=where)
            check_restored(state, timeline.tracker.state_dict(), where)
        replay_journal(timeline, Recovered(None, recovered.records), where)
        # Counted by the process that accepted them (input_path._handle does not subtract
        # them again when they are rejected at commit), as the entries load_state restores.
        for entry in (*timeline.entries, *timeline.scheduled):
            entry.restored = True

    def _first_snapshot(self, timeline: Timeline, line: str) -> str:
        """Snapshot ``timeline`` now (synchronously: start-up, a new ``state_file``)."""
        assert self.state is not None
        if self.paused:
            self.needs_snapshot = True
            return f"{line}; {self.warning}"
        try:
            self.state.snapshot(snapshot_document(timeline))
        except (JournalError, OSError) as exc:
            self._error = str(exc) if isinstance(exc, JournalError) else f"cannot write {self.path}: {exc}"
            return f"{line}; {self._error}"
        return line

    def _quarantine(self, timeline: Timeline, reason: str) -> str:
        """Move the bad files aside and snapshot the prior in their place; the one line to log."""
        journal = self.journal_path
        assert self.path is not None and journal is not None and self.state is not None
        try:
            for path in (self.path, journal):
                problem = regular_file_problem(path)
                if problem:
                    raise OSError(f"{problem}: not moved")
            self.state.lock.acquire()  # released by the failed recover(): moved by the owner only
            moved = self.state.quarantine()
            self.quarantined_to = moved[0] if moved else None
            self.state.recover()
        except Exception as exc:  # noqa: BLE001 -- a move or a fresh journal that fails: no checkpoints
            self.state.close()
            self.state = None
            self._error = f"cannot move bad checkpoint aside ({one_line(exc)}); checkpoints disabled"
            self.path = None
            return f"{reason}; {self._error}; started from the prior"
        where = f"moved it to {', '.join(str(p) for p in moved)}" if moved else "nothing to move"
        return self._first_snapshot(timeline, f"{reason}; {where}; started from the prior")

    def start_fresh(self, timeline: Timeline) -> str | None:
        """For a run-time ``state_file`` that does not exist yet: snapshot ``timeline`` there.
        One line saying why not, or None."""
        assert self.path is not None
        if not self.path.parent.is_dir():
            return f"cannot write {self.path}: directory {self.path.parent} does not exist"
        state = DurableState(
            self.path, self._limits, fsync=self._fsync, model_fingerprint=timeline.tracker.compiled.fingerprint
        )
        try:
            if not state.lock.acquire():
                return f"cannot write {self.path.parent} (no lock file can be made there)"
        except OSError as exc:  # StateFileLocked: the holder's pid
            return str(exc) if isinstance(exc, StateFileLocked) else f"cannot lock {self.path}: {one_line(exc)}"
        for path in (self.path, self.journal_path):
            if path is not None and path.exists():
                state.close()
                return f"{path} exists (restart the node with it to restore from it, or choose a new path)"
        self.state = state
        try:
            state.recover()
        except Exception as exc:  # noqa: BLE001 -- one line, nothing kept
            state.close()
            self.state = None
            return f"cannot write {self.path}: {one_line(exc)}"
        if state.read_only:
            state.close()
            self.state = None
            return f"cannot write {self.path}: {state.read_only}"
        self._first_snapshot(timeline, "")
        return self._error

    # -- per wake-up --------------------------------------------------------------------
    def _committer(self) -> GroupCommitter:
        if self.committer is None:
            assert self.state is not None
            self.committer = GroupCommitter(self.state)
        return self.committer

    def submit(self, records: list[dict[str, Any]], then: Callable[[], None] | None) -> bool:
        """:meth:`journal` of ``records`` alone, no snapshot decided; ``then()`` runs on the
        committer's thread once they are durable, or their commit failed.  False: the caller
        runs ``then`` itself."""
        return self.journal(records, (), [] if then is None else [(operator.call, then)], None)

    def journal(
        self,
        records: list[dict[str, Any]],
        items: Sequence[tuple[StampedEvent, int]],
        sends: Sends,
        timeline: Timeline | None,
    ) -> bool:
        """One wake-up's calls (``records``, then the ``insert_batch`` of ``items``) journalled,
        ``sends`` (the outputs' publishes) run once they are durable, and a snapshot of
        ``timeline`` (if given) queued behind them when due -- in one call into ``wbt_ros.durable``
        (``timeline_log.journal_calls``).  False: nothing queued (the queue is full, or a record
        was refused: the outputs are then sent behind the queue with no records), the caller
        sends itself; ``last_error`` says why and a snapshot follows."""
        self._log_faults()
        if self.state is None:
            return False
        may_snapshot = timeline is not None and not self._snapshot_in_flight and time.monotonic() >= self._retry_at
        try:
            queued, snapshot = journal_calls(
                self._committer(),
                records,
                items,
                sends,
                self._batch_done,
                timeline if may_snapshot else None,
                self.needs_snapshot,
                self._snapshot_done,
            )
        except (ValueError, JournalError) as exc:  # a record refused (or the committer closed): nothing queued
            self._error, self.needs_snapshot = f"journal: {one_line(exc, 300)}", True
            self.refused += 1
            try:
                sent = self._committer().submit([], self._batch_done, sends)
            except JournalError:
                sent = False
            if timeline is not None:
                self.snapshot_if_due(timeline)
            return sent
        if queued is None:
            self._error = (
                "journal: commit queue full (the disk is slower than the inputs); outputs published unjournalled"
            )
            self.refused += 1
            self.needs_snapshot = True
        else:
            self.records_submitted += queued
        if snapshot:
            self._snapshot_in_flight, self.needs_snapshot = True, False
        return queued is not None

    def _batch_done(self, ok: bool) -> None:
        """A journalled batch is on disk (``ok``) or its commit failed (committer's thread)."""
        if ok:
            self._error = None
        else:
            self.needs_snapshot = True
            self.failures += 1

    def snapshot_if_due(self, timeline: Timeline) -> None:
        """Queue a snapshot of ``timeline`` when due (journal long or old enough, or something
        the journal misses), at most one in flight and one retry a second after a failure."""
        self._log_faults()
        if self.state is None or self._snapshot_in_flight:
            return
        if not (self.needs_snapshot or self.state.snapshot_due()) or time.monotonic() < self._retry_at:
            return
        self._snapshot_in_flight, self.needs_snapshot = True, False
        self._committer().submit_snapshot(snapshot_document(timeline), self._snapshot_done)

    def _log_faults(self) -> None:
        """A storage fault's throttled log line (executor thread): the first at once, then at
        most one per :data:`FAULT_LOG_S` with how many checks found it since; its end once."""
        if self._log is None:
            return
        fault = self.last_error or (self.warning if self.paused else None)
        now = time.monotonic()
        if fault is None:
            if self._fault_logged is not None:
                self._fault_logged = None
                self._log("info", f"checkpoint: writing {self.path} again (storage fault over)")
            return
        if self._fault_logged is not None and now - self._fault_log_at < FAULT_LOG_S:
            return  # the fault's text may change (commit, then snapshot): the time throttles
        held = self.failures - self._failures_logged
        more = f" ({held} failed write(s) since the last such line)" if held and self._fault_logged else ""
        self._fault_logged, self._fault_log_at, self._failures_logged = fault, now, self.failures
        self._log("warning", f"checkpoint: {fault}{more}")

    def _snapshot_done(self, ok: bool) -> None:
        if not ok:
            self.needs_snapshot = True
            self.failures += 1
            self._retry_at = time.monotonic() + SNAPSHOT_RETRY_S
        self._snapshot_in_flight = False

    def close(self) -> None:
        """Commit what is queued (its outputs are published), stop the committer, close the files."""
        if self.committer is not None:
            self.committer.close()
            self.committer = None
        elif self.state is not None:
            self.state.close()

    # -- reporting ----------------------------------------------------------------------
    def describe(self) -> str:
        """Checkpoint state for /diagnostics."""
        if self.path is None:
            return self.last_error or "disabled"
        if self.paused:
            return f"WARN: {self.warning} ({self.refused} wake-ups not journalled)"
        if self.last_error:
            return f"ERROR: {self.last_error} ({self.refused} wake-ups not journalled)"
        s = self.state
        text = (
            f"ok: {self.path} (journal: {s.commits if s else 0} commits, {self.records_submitted} records, "
            f"{s.bytes_written if s else 0} bytes written, {s.snapshots if s else 0} snapshots, "
            f"{self.refused} refused)"
        )
        if self.quarantined_to is not None:
            text += f"; bad checkpoint quarantined to {self.quarantined_to} at start-up"
        if self.restore_warning:
            text += f"; at start-up: {self.restore_warning}"
        return text


def node_log(node: Any) -> Callable[[str, str], None]:
    """``log(level, line)`` on ``node``'s logger (``level``: ``"warning"`` or ``"info"``); one
    call site per level, as rclpy's logger refuses a call site whose severity changes."""

    def log(level: str, line: str) -> None:
        if level == "warning":
            node.get_logger().warning(line)
        else:
            node.get_logger().info(line)

    return log
