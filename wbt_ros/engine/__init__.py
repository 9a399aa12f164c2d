"""Exact belief filtering and decisions (numpy only; never imports pgmpy or pandas)."""

from .belief import Belief, Summary, prior, summarise
from .checkpoint import CheckpointError, quarantine, read_checkpoint, write_checkpoint
from .decision import (
    OBJECTIVES,
    Recommendation,
    expected_utilities,
    policy_by_bin,
    policy_by_intention,
    policy_cost_sweep,
    recommend,
    value_of_information,
)
from .events import Contributor, Event, Reset, RiderIntention, RiderReport, RobotAction, ScooterAction
from .kernels import CompiledModel
from .prediction import predict, scooter_curve
from .report_likelihood import ReportLikelihood
from .tracker import BeliefTracker, EventRejected, Outcome

__all__ = [
    "Belief",
    "Summary",
    "prior",
    "summarise",
    "CheckpointError",
    "quarantine",
    "read_checkpoint",
    "write_checkpoint",
    "OBJECTIVES",
    "Recommendation",
    "expected_utilities",
    "policy_by_bin",
    "policy_by_intention",
    "policy_cost_sweep",
    "recommend",
    "value_of_information",
    "Contributor",
    "Event",
    "Reset",
    "RiderIntention",
    "RiderReport",
    "RobotAction",
    "ScooterAction",
    "CompiledModel",
    "predict",
    "scooter_curve",
    "ReportLikelihood",
    "BeliefTracker",
    "EventRejected",
    "Outcome",
]
