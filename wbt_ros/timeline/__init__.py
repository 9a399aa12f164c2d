"""Time ordering around the engine's filter: the reorder window and exact rewind, one batch
insert path, commits, trips, other road users, decision timeouts, and the checkpoint form.

The filter and decisions (belief, tracker, kernels, look-ahead) are ``wbt_ros.engine``; this
package never touches their internals, and ``engine`` never imports it.  What other packages
use is listed in ``__all__`` (docs/contributing.md's layout table).
"""

from ..engine.tracker_outputs import OutputRequest
from .checkpoint_document import check_restored, validate_checkpoint
from .fold_rules import TripModels, road_user_label
from .fold_state import ENDED_TRIPS_KEPT, MAX_TRACKED_AGENTS, RECENT_EVICTIONS_KEPT, FoldState
from .records import (
    MAX_BATCH_INPUTS,
    MAX_HISTORY_ENTRIES,
    MAX_SCHEDULED_ENTRIES,
    BatchResult,
    Committed,
    Entry,
    EventTooNew,
    EventTooOld,
    InsertResult,
    Outputs,
    RestoredTrip,
)
from .stamped_event import KIND_RANK, MAX_STAMP_NS, TIMEOUT_PRODUCER, StampedEvent
from .timeline import DEFAULT_MAX_FUTURE_S, Timeline

__all__ = [
    "DEFAULT_MAX_FUTURE_S",
    "ENDED_TRIPS_KEPT",
    "KIND_RANK",
    "MAX_BATCH_INPUTS",
    "MAX_HISTORY_ENTRIES",
    "MAX_SCHEDULED_ENTRIES",
    "MAX_STAMP_NS",
    "MAX_TRACKED_AGENTS",
    "RECENT_EVICTIONS_KEPT",
    "TIMEOUT_PRODUCER",
    "BatchResult",
    "Committed",
    "Entry",
    "EventTooNew",
    "EventTooOld",
    "FoldState",
    "InsertResult",
    "OutputRequest",
    "Outputs",
    "RestoredTrip",
    "StampedEvent",
    "Timeline",
    "TripModels",
    "check_restored",
    "road_user_label",
    "validate_checkpoint",
]
