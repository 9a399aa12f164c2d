"""The node's durable state (ROS-free): snapshots plus an append-only, checksummed journal of
the accepted inputs since, written with one fsync per executor wake-up (group commit).

Used by the node's ``node/belief_store.py`` (and ``node/input_path.py``), in this order:

1. Start-up, in place of ``BeliefStore.restore``: ``store = DurableState(path, model_fingerprint=fp)``;
   ``rec = store.recover()`` (it takes ``PATH.lock`` first: :class:`~.lock.StateFileLocked` when
   another node holds it; ``rec.warnings`` for a foreign or missing journal, ``store.read_only``
   for a directory that cannot be written; on :class:`JournalCorrupt`: ``store.quarantine()``, warn, recover
   again); ``timeline_log.restore(timeline, rec, where, lambda doc: validate_checkpoint(doc,
   fingerprint, where))`` then ``check_restored``; on CheckpointError/JournalCorrupt reset the
   timeline, quarantine, recover again; if ``rec.migrated`` or ``rec.unbound`` snapshot at once; then
   ``committer = GroupCommitter(store)``.
2. Inputs: every ``timeline.insert`` (rejected ones too) appends ``insert_record(se, now)`` to the
   wake-up's list, every advance ``advance_record(now)``, ``~/reset`` ``RESET_RECORD`` plus a snapshot.
3. Publishing: the wake-up's outputs are built on the executor, not published; one call,
   ``timeline_log.journal_calls(committer, records, items, sends, then, timeline, ...)``, frames
   the wake-up's records and its ``insert_batch`` inputs, queues them with ``sends`` (the
   pre-built publishes, ``(publisher.publish, message)``) and ``then(ok)`` (the node's
   accounting), and queues ``submit_snapshot(snapshot_document(timeline))`` behind them when a
   snapshot is wanted or ``store.snapshot_due()``.  On the committer's thread, once the records
   are on disk (or their commit failed: published anyway, diagnostics ERROR with
   ``committer.last_error``), the sends run, then ``then``; a full queue: the caller publishes.
4. ``committer.close()`` at shutdown and when ``state_file`` changes (it releases the lock)."""

from .committer import GroupCommitter
from .records import MAX_RECORD_BYTES, JournalCorrupt
from .store import DurableState, JournalError, Limits, Recovered

__all__ = [
    "MAX_RECORD_BYTES",
    "DurableState",
    "GroupCommitter",
    "JournalCorrupt",
    "JournalError",
    "Limits",
    "Recovered",
]
