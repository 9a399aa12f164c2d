"""The node's durable state (ROS-free): snapshots plus an append-only, checksummed journal of
the accepted inputs since, written with one fsync per executor wake-up (group commit).

Used by the node's ``node/belief_store.py`` (and ``node/input_path.py``), in this order:

1. Start-up, in place of ``BeliefStore.restore``: ``store = DurableState(path)``;
   ``rec = store.recover()`` (on :class:`JournalCorrupt`: ``store.quarantine()``, warn, recover
   again); ``timeline_log.restore(timeline, rec, where, lambda doc: validate_checkpoint(doc,
   fingerprint, where))`` then ``check_restored``; on CheckpointError/JournalCorrupt reset the
   timeline, quarantine, recover again; if ``rec.migrated`` snapshot at once; then
   ``committer = GroupCommitter(store)``.
2. Inputs: every ``timeline.insert`` (rejected ones too) appends ``insert_record(se, now)`` to the
   wake-up's list, every advance ``advance_record(now)``, ``~/reset`` ``RESET_RECORD`` plus a snapshot.
3. Publishing: outputs are built, not published, in the input callback; a GuardCondition
   triggered by the wake-up's first input runs after the queued messages, swaps out records and
   outputs and calls ``committer.submit(records, then=publish)`` (on ``ok=False`` or a full queue:
   publish anyway, diagnostics ERROR with ``committer.last_error``); then, if
   ``store.snapshot_due()``, ``committer.submit_snapshot(snapshot_document(timeline))``.
   ``then`` runs on the committer's thread: it only publishes pre-built messages.
4. ``committer.close()`` at shutdown and when ``state_file`` changes."""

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
