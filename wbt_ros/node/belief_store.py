"""Where the node's belief survives a crash: a snapshot plus a journal of the calls since it.

Built on :mod:`wbt_ros.durable` (``DurableState`` + ``GroupCommitter`` + ``timeline_log``):
each executor wake-up's timeline calls are journalled with one group commit, on the
committer's thread, *before* the outputs they caused are published (:meth:`BeliefStore.journal`:
one call into ``wbt_ros.durable`` per wake-up, which also queues a snapshot when the journal is
long or old enough, ``snapshot_due``); a snapshot is also written after ``~/reset`` and a model
change.  Restart = snapshot + journal, the same state as the uninterrupted run.  This module
holds the store's state, its per-wake-up journal and its report; what start-up makes of the
files is :mod:`.checkpoint_restore`, the throttled fault lines :mod:`.fault_log` (each read
alone).  The node's policy, as before the journal:

* at start-up (or a run-time ``state_file`` change) the files are restored, migrated or
  moved aside by the policy of :mod:`.checkpoint_restore`; one node per state file: held by
  another process, :class:`StateFileLocked` (one line naming its pid) is raised at start-up and
  returned as the refusal at run time; a foreign or missing journal is :attr:`warning`
  (diagnostics WARN until ``~/reset``);
* a failed commit or a full commit queue is reported (``last_error``, diagnostics ERROR), the
  outputs are published anyway and a snapshot is retried (at most once a second) so the
  journal is whole again -- re-created, with the state after everything, once a removed
  directory is back; the node keeps running on the in-memory belief;
* a directory that cannot be written at start-up: the checkpoint is restored read-only and
  checkpoints are paused ("cannot write", diagnostics WARN), retried once a second;
* every storage fault is logged, at most once per ``fault_log.FAULT_LOG_S`` (with how many
  faults the line stands for), and its end is logged once (:mod:`.fault_log`).
"""

from __future__ import annotations

import operator
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..durable import DurableState, GroupCommitter, JournalError, Limits
from ..durable.committer import Sends
from ..durable.lock import StateFileLocked
from ..durable.timeline_log import journal_calls, snapshot_document
from ..engine.checkpoint import one_line
from ..timeline import StampedEvent, Timeline
from .checkpoint_restore import (
    bad_checkpoint_reason,
    load_recovered,
    move_aside,
    open_fresh,
    open_state,
    refuse_non_regular,
    restored_line,
)
from .fault_log import FaultLog

#: Seconds between snapshot attempts after one failed.
SNAPSHOT_RETRY_S = 1.0

__all__ = ["SNAPSHOT_RETRY_S", "BeliefStore", "StateFileLocked"]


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
        self._faults = None if log is None else FaultLog(log)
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

        Never raises for what the files hold (:mod:`.checkpoint_restore`)."""
        timeline = new_timeline()
        if self.path is None:
            return timeline, "checkpoints disabled (state_file is empty)"
        where = str(self.path)
        self.state = open_state(self.path, self._limits, self._fsync, timeline)
        try:
            refuse_non_regular((self.path, self.journal_path))
            recovered = self.state.recover()
            load_recovered(timeline, recovered, where)
        except StateFileLocked:
            self.state.close()
            self.state = None
            raise
        except Exception as exc:  # noqa: BLE001 -- see checkpoint_restore's docstring: restore or quarantine
            timeline = new_timeline()
            return timeline, self._quarantine(timeline, bad_checkpoint_reason(exc, where))
        if recovered.snapshot is None and not recovered.records:
            return timeline, self._first_snapshot(timeline, f"no checkpoint at {self.path}; started from the prior")
        self.restored_from = str(self.path)
        line = restored_line(self.path, recovered, timeline)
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
            moved = move_aside(self.state, (self.path, journal))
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
        """For a run-time ``state_file`` that does not exist yet (on a new store): snapshot
        ``timeline`` there.  One line saying why not, or None."""
        assert self.path is not None
        state = open_fresh(self.path, self.journal_path, self._limits, self._fsync, timeline)
        if isinstance(state, str):
            return state
        self.state = state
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
        """A storage fault's throttled log line (executor thread; :class:`~.fault_log.FaultLog`)."""
        if self._faults is not None:
            self._faults.check(self.last_error or (self.warning if self.paused else None), self.failures, self.path)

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
