"""The node's health as one /diagnostics status: level rules and the key/value list.

Levels:

* ERROR: the last journal commit or snapshot failed, or the commit queue was full (the
  belief would not survive a restart).
* WARN:  checkpoints are paused (the state file's directory could not be written at start-up),
  or the journal beside the snapshot was another store's or missing at start-up (until ``~/reset``).
* WARN:  the rider store cannot be opened (trips run on the population model) or a trip-end
  write is being retried.
* WARN:  ``use_sim_time`` is true and no ``/clock`` has been received (every input is rejected).
* WARN:  inputs were rejected, or a decision was closed by ``decision_timeout_s``, since the
  previous diagnostics message, or a bad checkpoint was quarantined at start-up (until the
  next ``~/reset``).
* OK:    otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class InputCounters:
    """Counts of this process since start-up (the lifecycle node: since ``configure``), not of
    the checkpoint's life; ``rejected_since_report`` is cleared by each diagnostics message.

    ``accepted`` counts inputs this process accepted, less those of them rejected later (held,
    then not fitting): never negative, since events restored from a checkpoint that are
    rejected later count as rejections only."""

    accepted: int = 0
    rejected: int = 0
    rejected_since_report: int = 0
    duplicates: int = 0
    last_rejection: str = ""
    rejected_by_topic: dict[str, int] = field(default_factory=dict)
    batches: int = 0  # executor wake-ups that inserted inputs (one timeline.insert_batch each)
    largest_batch: int = 0
    queue_full: int = 0  # inputs rejected because the node's input queue was full

    def reject(self, topic: str, reason: str) -> None:
        self.rejected += 1
        self.rejected_since_report += 1
        self.rejected_by_topic[topic] = self.rejected_by_topic.get(topic, 0) + 1
        self.last_rejection = f"{topic}: {reason}"


def health(
    counters: InputCounters,
    checkpoint_error: str | None,
    quarantined: bool,
    timeouts_since_report: int = 0,
    last_timeout: str = "",
    clock_problem: str | None = None,
    checkpoint_warning: str | None = None,
    rider_problem: str | None = None,
) -> tuple[str, str]:
    """(level, message) for the status."""
    if checkpoint_error:
        return "ERROR", f"checkpoint: {checkpoint_error}"
    if checkpoint_warning:
        return "WARN", f"checkpoint: {checkpoint_warning}"
    if rider_problem:
        return "WARN", rider_problem
    if clock_problem:
        return "WARN", f"{clock_problem}; every input is rejected until one arrives"
    if timeouts_since_report:
        return "WARN", f"stale decision: {last_timeout}"
    if counters.rejected_since_report:
        return "WARN", f"{counters.rejected_since_report} input(s) rejected; last: {counters.last_rejection}"
    if quarantined:
        return "WARN", "a bad checkpoint was quarantined at start-up; started from the prior"
    return "OK", "tracking"
