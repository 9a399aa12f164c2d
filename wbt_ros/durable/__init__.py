"""The node's durable state (ROS-free): snapshots plus an append-only, checksummed journal of
the accepted inputs since, written with one fsync per executor wake-up (group commit)."""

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
