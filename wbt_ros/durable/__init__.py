"""The node's durable state (ROS-free): snapshots plus an append-only, checksummed journal of
the accepted inputs since, written with one fsync per executor wake-up (group commit)."""

from .records import MAX_RECORD_BYTES, JournalCorrupt
from .store import DurableState, JournalError, Limits, Recovered

__all__ = ["MAX_RECORD_BYTES", "DurableState", "JournalCorrupt", "JournalError", "Limits", "Recovered"]
