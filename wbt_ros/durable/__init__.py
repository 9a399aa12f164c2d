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
3. Publishing: outputs are built, not published, in the input callback; a GuardCondition
   triggered by the wake-up's first input runs after the queued messages, swaps out records and
   outputs and calls ``committer.submit(records, then=publish)`` (on ``ok=False`` or a full queue:
   publish anyway, diagnostics ERROR with ``committer.last_error``); then, if
   ``store.snapshot_due()``, ``committer.submit_snapshot(snapshot_document(timeline))``.
   ``then`` runs on the committer's thread: it only publishes pre-built messages.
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
