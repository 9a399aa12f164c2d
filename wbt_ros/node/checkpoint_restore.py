"""What the node makes of the files at ``state_file`` when it opens them: restore or quarantine.

Split out of :mod:`.belief_store` (which keeps the store's state and its per-wake-up journal):
these are the judgements about the files on disk, each a function of what it is given, so the
start-up policy reads in one place.  :class:`~.belief_store.BeliefStore` applies their answers
(which state it holds, what it reports).  The policy:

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
  and at a run-time ``state_file`` change; held by another process, ``StateFileLocked`` (one
  line naming its pid) is raised at start-up and returned as the refusal at run time;
* a journal of another store or model beside the snapshot is moved aside and the snapshot
  restored alone, a snapshot without its journal restored with a warning that records may be
  missing (diagnostics WARN until ``~/reset``); files written before store ids restore and are
  bound at once (said in the restore line);
* a directory that cannot be written at start-up: the checkpoint is restored read-only and
  checkpoints are paused ("cannot write", diagnostics WARN), retried once a second.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..durable import DurableState, Limits, Recovered
from ..durable.lock import StateFileLocked
from ..durable.timeline_log import restore as replay_journal
from ..engine.checkpoint import CheckpointError, one_line
from ..files import regular_file_problem
from ..timeline import Timeline, check_restored, validate_checkpoint

#: Characters of a bad checkpoint's reason kept in the one line that says why it was moved.
REASON_CHARS = 400


def open_state(path: Path, limits: Limits | None, fsync: bool, timeline: Timeline) -> DurableState:
    """The durable state at ``path`` for ``timeline``'s model (nothing read or locked yet)."""
    return DurableState(path, limits, fsync=fsync, model_fingerprint=timeline.tracker.compiled.fingerprint)


def refuse_non_regular(paths: Sequence[Path | None]) -> None:
    """OSError naming the first of ``paths`` that exists and is not a regular file: a FIFO would
    block the node for good, ``/dev/zero`` would fill its memory."""
    for path in paths:
        assert path is not None
        problem = regular_file_problem(path)
        if problem:
            raise OSError(problem)


def load_recovered(timeline: Timeline, recovered: Recovered, where: str) -> None:
    """``recovered`` (snapshot validated, then the journal replayed) into ``timeline``; raises
    whatever a bad file provokes (the caller drops ``timeline`` whole)."""
    if recovered.snapshot is not None:
        state = validate_checkpoint(recovered.snapshot, timeline.tracker.compiled.fingerprint, where)
        timeline.load_state(state, where=where)
        check_restored(state, timeline.tracker.state_dict(), where)
    replay_journal(timeline, Recovered(None, recovered.records), where)
    # Counted by the process that accepted them (input_path._handle does not subtract
    # them again when they are rejected at commit), as the entries load_state restores.
    for entry in (*timeline.entries, *timeline.scheduled):
        entry.restored = True


def bad_checkpoint_reason(exc: Exception, where: str) -> str:
    """Why the files at ``where`` were not restored, one line of at most :data:`REASON_CHARS`:
    the text of a checkpoint or value error, else the exception's kind and first line."""
    reason = str(exc) if isinstance(exc, (CheckpointError, ValueError)) else f"{where}: bad checkpoint"
    if not isinstance(exc, (CheckpointError, ValueError)):
        reason += f" ({one_line(exc)})"
    return " ".join(reason.split())[:REASON_CHARS]


def restored_line(path: Path, recovered: Recovered, timeline: Timeline) -> str:
    """The start-up line of a successful restore (before its warnings)."""
    tr = timeline.tracker
    return (
        f"restored belief from {path} ({recovered.describe()}: {tr.events_processed} interaction "
        f"events, phase {tr.phase}, {len(timeline.entries)} event(s) of history in the reorder window)"
    )


def move_aside(state: DurableState, paths: Sequence[Path]) -> list[Path]:
    """Move the bad files of ``state`` aside (``<name>.bad-<UTC time>``); where they went.
    Raises when one is not a regular file (never moved) or the move fails."""
    for path in paths:
        problem = regular_file_problem(path)
        if problem:
            raise OSError(f"{problem}: not moved")
    state.lock.acquire()  # released by the failed recover(): moved by the owner only
    return state.quarantine()


def open_fresh(
    path: Path, journal: Path | None, limits: Limits | None, fsync: bool, timeline: Timeline
) -> DurableState | str:
    """For a run-time ``state_file`` that does not exist yet: its durable state, locked and
    writable, or one line saying why not (nothing is kept open then)."""
    if not path.parent.is_dir():
        return f"cannot write {path}: directory {path.parent} does not exist"
    state = open_state(path, limits, fsync, timeline)
    try:
        if not state.lock.acquire():
            return f"cannot write {path.parent} (no lock file can be made there)"
    except OSError as exc:  # StateFileLocked: the holder's pid
        return str(exc) if isinstance(exc, StateFileLocked) else f"cannot lock {path}: {one_line(exc)}"
    for existing in (path, journal):
        if existing is not None and existing.exists():
            state.close()
            return f"{existing} exists (restart the node with it to restore from it, or choose a new path)"
    try:
        state.recover()
    except Exception as exc:  # noqa: BLE001 -- one line, nothing kept
        state.close()
        return f"cannot write {path}: {one_line(exc)}"
    if state.read_only:
        state.close()
        return f"cannot write {path}: {state.read_only}"
    return state
