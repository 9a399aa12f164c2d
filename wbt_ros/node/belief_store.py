"""Where the node's belief survives a crash: restore at start-up, save after every input.

Wraps the engine's checkpoint functions with the node's policy:

* no file at start-up -> start from the prior and write it (so an unwritable path shows up
  in /diagnostics at once, not after the first event);
* corrupt, foreign-model or inconsistent file -> say why (one line), move it aside with
  ``engine.checkpoint.quarantine`` (never overwritten), start from the prior.  *Any* failure
  counts: the file read, ``checkpoint_document.validate_checkpoint``, ``Timeline.load_state``
  and ``check_restored`` may raise whatever a hostile file provokes (RecursionError,
  AttributeError, ...), and a node that crashed on it would crash again at every restart;
* a path that is not a regular file (FIFO, device, directory) is never read nor moved (the
  parameter check refuses it first; one swapped in later disables checkpoints);
* the checkpoint's directory must exist: the node never creates directories (start-up
  refuses a ``state_file`` in a missing directory; a directory removed later is a failed save);
* a failed save is reported (``last_error``) and retried on the next input; the node keeps
  running on the in-memory belief.
"""

from __future__ import annotations

from pathlib import Path

from ..engine.checkpoint import CheckpointError, one_line, quarantine, read_checkpoint, write_checkpoint
from ..engine.checkpoint_document import check_restored, validate_checkpoint
from ..engine.timeline import Timeline
from ..files import regular_file_problem


class BeliefStore:
    """``path=None`` disables checkpoints; every method is then a no-op."""

    def __init__(self, path: str | Path | None):
        self.path = Path(path) if path else None
        self.quarantined_to: Path | None = None
        self.last_error: str | None = None
        self.saves = 0
        self.restored_from: str | None = None

    @property
    def enabled(self) -> bool:
        return self.path is not None

    def restore(self, timeline: Timeline) -> str:
        """Load the checkpoint into ``timeline`` if valid; return one line saying what happened.

        Never raises for what the file holds: a bad file leaves ``timeline`` as it was given
        (every attribute ``load_state`` may have set half-way is put back) at the prior."""
        if self.path is None:
            return "checkpoints disabled (state_file is empty)"
        where = str(self.path)
        attributes = getattr(timeline, "__dict__", None)  # a Timeline with __slots__ has none: reset() only
        before = dict(attributes) if attributes is not None else None
        try:
            doc = read_checkpoint(self.path)
            state = validate_checkpoint(doc, timeline.tracker.compiled.fingerprint, where)
            timeline.load_state(state, where=where)
            check_restored(state, timeline.tracker.state_dict(), where)
        except FileNotFoundError:
            self.save(timeline)
            return f"no checkpoint at {self.path}; started from the prior"
        except Exception as exc:  # noqa: BLE001 -- see the module docstring: restore or quarantine
            if attributes is not None and before is not None:
                attributes.clear()
                attributes.update(before)
            timeline.reset()
            reason = str(exc) if isinstance(exc, CheckpointError) else f"{where}: bad checkpoint ({one_line(exc)})"
            return self._quarantine(timeline, reason[:400])
        self.restored_from = str(self.path)
        tr = timeline.tracker
        return (
            f"restored belief from {self.path} ({tr.events_processed} interaction events, phase {tr.phase}, "
            f"{len(timeline.entries)} event(s) of history in the reorder window)"
        )

    def _quarantine(self, timeline: Timeline, reason: str) -> str:
        """Move the bad file aside and write the prior in its place; the one line to log."""
        assert self.path is not None
        problem = regular_file_problem(self.path)
        try:
            if problem:
                raise OSError(f"{problem}: not moved")
            self.quarantined_to = quarantine(self.path)
        except OSError as move_exc:
            self.last_error = f"cannot move bad checkpoint aside ({move_exc}); checkpoints disabled"
            self.path = None
            return f"{reason}; {self.last_error}; started from the prior"
        self.save(timeline)
        return f"{reason}; moved it to {self.quarantined_to}; started from the prior"

    def save(self, timeline: Timeline) -> bool:
        """Atomic write of the timeline state (belief + reorder history); False (and ``last_error``) on failure."""
        if self.path is None:
            return True
        if not self.path.parent.is_dir():  # never create directories (see parameters._state_file)
            self.last_error = f"cannot write {self.path}: directory {self.path.parent} does not exist"
            return False
        try:
            write_checkpoint(self.path, timeline.state_dict())
        except OSError as exc:
            self.last_error = f"cannot write {self.path}: {exc.strerror or exc}"
            return False
        self.last_error = None
        self.saves += 1
        return True

    def describe(self) -> str:
        """Checkpoint state for /diagnostics."""
        if self.path is None:
            return self.last_error or "disabled"
        if self.last_error:
            return f"ERROR: {self.last_error}"
        text = f"ok: {self.path} ({self.saves} writes)"
        if self.quarantined_to is not None:
            text += f"; bad checkpoint quarantined to {self.quarantined_to} at start-up"
        return text
