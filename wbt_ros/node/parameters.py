"""The node's parameters: one table of names, defaults, meanings, ranges and checks.

This table is the single source for the ParameterDescriptors the node declares, the checks
its run-time callback applies, and (by hand) the table in docs/node.md and ``params/scooter.yaml``
(tests/test_parameter_docs.py checks all three).
Validation here is pure (no rclpy); the node turns failures into start-up errors or
``SetParametersResult(successful=False, reason=...)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..engine.decision import OBJECTIVES
from ..engine.lookahead import INTENTION_MODELS, MAX_HORIZON, Planning, parse_schedule
from ..engine.query_value import MAX_QUERY_COST, parse_query_costs
from ..engine.report_likelihood import DEFAULT_SD_BINS
from ..engine.text_bounds import identity_problem
from ..files import regular_file_problem
from ..paths import DEFAULT_MODEL


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    default: Any
    description: str
    constraints: str = ""
    float_range: tuple[float, float] | None = None
    int_range: tuple[int, int] | None = None
    read_only: bool = False
    check: Callable[[Any], str | None] | None = None

    @property
    def type_name(self) -> str:
        return {bool: "bool", int: "integer", float: "double", str: "string"}[type(self.default)]


def _objective(value: Any) -> str | None:
    return None if value in OBJECTIVES else f"must be one of {', '.join(OBJECTIVES)}, got {value!r}"


def _model_file(value: Any) -> str | None:
    """A non-empty path that is not a FIFO, device or directory (``os.stat`` only: never blocks).
    Whether it exists and is a valid model is the model loader's to say."""
    if not (isinstance(value, str) and value.strip()):
        return "must be a non-empty path"
    problem = regular_file_problem(Path(value).expanduser())
    return f"must be a regular file: {problem}" if problem else None


def _state_file(value: Any) -> str | None:
    """Directory policy: the node never creates directories (a typo such as /var/lib/wtb/
    would otherwise become a new tree, silently); the checkpoint's directory must exist."""
    if not value:
        return None
    path = Path(value).expanduser()
    problem = regular_file_problem(path)
    if problem:  # never read (a FIFO would block) nor moved aside (it may be /dev/null)
        return f"must be a regular file or a new path: {problem}"
    if not path.parent.is_dir():
        return (
            f"directory {str(path.parent)!r} does not exist (the node does not create directories: "
            f"create it first), got {value!r}"
        )
    return None


SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "model_file",
        str(DEFAULT_MODEL),
        "Fitted model (YAML, 'wbt model check FILE'). Setting it at run time loads and "
        "validates the file first (refused with the reason if invalid); if its CPDs differ "
        "(fingerprint) the belief is reset to the new model's prior, else it is kept.",
        "regular file (at most 8 MiB) holding a wbt_ros model; relative paths are relative to the working directory",
        check=_model_file,
    ),
    ParameterSpec(
        "objective",
        "wellbeing",
        "What the recommendation maximises: wellbeing (rider w), trust (rider t) or "
        "tradeoff (w + wO - yield_cost when yielding).",
        "one of: " + ", ".join(OBJECTIVES),
        check=_objective,
    ),
    ParameterSpec(
        "yield_cost",
        0.0,
        "Cost C of yielding in the tradeoff objective, in utility units (w and wO are on "
        "[0, 1], so C >= 2 always recommends unyield). Ignored by the other objectives.",
        "0.0 <= yield_cost <= 2.0",
        float_range=(0.0, 2.0),
    ),
    ParameterSpec(
        "report_sd_bins",
        DEFAULT_SD_BINS,
        "Width (standard deviation, in bins) of the self-report likelihood: how far a "
        "1..7 rider report may sit from the tracked state. 0 = exact evidence.",
        "0.0 <= report_sd_bins <= 10.0",
        float_range=(0.0, 10.0),
    ),
    ParameterSpec(
        "state_file",
        "",
        "Belief checkpoint: a snapshot at this path plus <path>.journal. Empty = no "
        "checkpoints. When set, the node restores from them at start-up (a corrupt or "
        "foreign file is moved aside to <name>.bad-<time>; an old single-file checkpoint "
        "is migrated) and journals every wake-up's inputs before publishing their outputs. At "
        "run time it may be pointed at a new file that does not exist yet. Its "
        "directory must exist: the node does not create directories.",
        "regular file or new path in an existing directory, or empty",
        check=_state_file,
    ),
    ParameterSpec(
        "warn_throttle_s",
        1.0,
        "At most one 'rejected input' warning per input topic per this many seconds; "
        "suppressed rejections are still counted in /diagnostics.",
        "0.0 <= warn_throttle_s <= 3600.0 (0 = warn on every rejection)",
        float_range=(0.0, 3600.0),
    ),
    ParameterSpec(
        "diagnostics_period_s",
        1.0,
        "Period of the /diagnostics status, in seconds.",
        "0.1 <= diagnostics_period_s <= 60.0",
        float_range=(0.1, 60.0),
    ),
    ParameterSpec(
        "reorder_window_s",
        0.25,
        "How late (by header stamp, against the node's clock) an input may arrive and still "
        "be put in its place in time: the belief is rewound to before its stamp and the later "
        "events re-applied (exact). Older inputs are rejected, naming their age. An input that "
        "does not fit the protocol is held this long (a late event may still make it fit) "
        "before it is reported as rejected. 0 = strict arrival order.",
        "0.0 <= reorder_window_s <= 10.0",
        float_range=(0.0, 10.0),
    ),
    ParameterSpec(
        "max_future_s",
        0.5,
        "How far ahead of the node's clock (by header stamp) an input may be stamped. Further "
        "ahead is rejected, naming its lead (a producer clock ahead, or a bad stamp); within it "
        "the input waits, not applied, until the clock reaches its stamp, so nothing stamped "
        "ahead changes earlier outputs. Assumes NTP-synchronised clocks (docs/node.md).",
        "0.0 <= max_future_s <= 60.0",
        float_range=(0.0, 60.0),
    ),
    ParameterSpec(
        "decision_timeout_s",
        10.0,
        "A decision still open this long after its contributor 'scooter' stamp is closed "
        "with the scooter action unknown (both actions weighted 1/2), with a WARN in "
        "/diagnostics naming it. A real scooter_action stamped earlier and arriving within "
        "reorder_window_s still wins. 0 = never (a lost scooter_action then blocks robot events).",
        "0.0 <= decision_timeout_s <= 3600.0",
        float_range=(0.0, 3600.0),
    ),
    ParameterSpec(
        "max_other_agents",
        8,
        "Most other road users (other_id) tracked at once, each with its own P(wO); beyond it "
        "the least recently seen one is forgotten (logged).",
        "1..1000",
        int_range=(1, 1000),
    ),
    ParameterSpec(
        "batch_period_s",
        0.005,
        "How long the node collects inputs after the first one of a wake-up before it inserts them "
        "as one batch (one rewind, one publish per batch; a recommendation still follows every "
        "decision opening), in seconds: each input's outputs come at most this much later. 0 = "
        "right after the messages ready now.",
        "0.0 <= batch_period_s <= 0.05; read-only (set at start-up)",
        float_range=(0.0, 0.05),
        read_only=True,
    ),
    ParameterSpec(
        "input_queue_depth",
        1000,
        "History depth the input subscriptions announce; they are reliable and keep-all, so the "
        "node's reader never overwrites an input (what the middleware drops is counted: docs/node.md#qos).",
        "1..10000; read-only (set at start-up)",
        int_range=(1, 10000),
        read_only=True,
    ),
    ParameterSpec(
        "output_queue_depth",
        1000,
        "History depth of the streaming outputs (expected_utility, belief, summary). "
        "recommended_action always has depth 1 (latched).",
        "1..10000; read-only (set at start-up)",
        int_range=(1, 10000),
        read_only=True,
    ),
)

EXECUTORS = ("single_threaded", "events")


def _executor(value: Any) -> str | None:
    return None if value in EXECUTORS else f"must be one of {', '.join(EXECUTORS)}, got {value!r}"


SPECS += (
    ParameterSpec(
        "executor",
        "events",
        "rclpy executor that runs the node's callbacks (wbt-node only): events = "
        "rclpy.experimental.EventsExecutor (C++ event queue, higher zero-loss rate), "
        "single_threaded = rclpy's classic SingleThreadedExecutor.",
        "one of: " + ", ".join(EXECUTORS) + "; read-only (set at start-up)",
        read_only=True,
        check=_executor,
    ),
)


def _intentions(value: Any) -> str | None:
    return None if value in INTENTION_MODELS else f"must be one of {', '.join(INTENTION_MODELS)}, got {value!r}"


def _schedule(value: Any) -> str | None:
    if not isinstance(value, str):
        return "must be a string"
    try:
        parse_schedule(value)
    except ValueError as exc:
        return f"must be empty or a comma-separated list of robot/scooter ({exc})"
    return None


SPECS += (
    ParameterSpec(
        "planning_horizon",
        1,
        "Events the recommendation looks ahead: 1 = the paper's myopic CIM (utility right "
        "after this scooter action); H > 1 = the action maximising the expected utility summed "
        "over this and the next H-1 events, later scooter decisions taken optimally (exact "
        "expectimax). expected_utility then carries those sums.",
        f"1..{MAX_HORIZON}",
        int_range=(1, MAX_HORIZON),
    ),
    ParameterSpec(
        "planning_p_scooter",
        0.5,
        "Look-ahead only: probability that a later event is the scooter's (else the robot's), "
        "used when planning_schedule is empty.",
        "0.0 <= planning_p_scooter <= 1.0",
        float_range=(0.0, 1.0),
    ),
    ParameterSpec(
        "planning_schedule",
        "",
        "Look-ahead only: known contributors of the events after this decision, comma-separated, "
        "repeated cyclically (e.g. 'robot,scooter' = the study's alternation). Empty = use "
        "planning_p_scooter.",
        "empty or e.g. robot,scooter",
        check=_schedule,
    ),
    ParameterSpec(
        "planning_p_robot_yield",
        0.5,
        "Look-ahead only: probability that the robot yields at a later robot event.",
        "0.0 <= planning_p_robot_yield <= 1.0",
        float_range=(0.0, 1.0),
    ),
    ParameterSpec(
        "planning_intentions",
        "marginalised",
        "Look-ahead only: marginalised = later intentions are not stated (summed out, as the "
        "tracker does without one); stated = the rider will state one before each later decision.",
        "one of: " + ", ".join(INTENTION_MODELS),
        check=_intentions,
    ),
)


def _rider_id(value: Any) -> str | None:
    return identity_problem(value, "value") if value else None


SPECS += (
    ParameterSpec(
        "rider_id",
        "",
        "The rider (an opaque id, never personal data) of every std_msgs input and of a typed "
        "event whose rider_id is empty. A trip's rider is fixed by its first event; an event "
        "naming another rider within the trip is rejected. Empty = no rider.",
        "empty, or at most 64 characters from ASCII letters, digits and _-.:/@+#",
        check=_rider_id,
    ),
    ParameterSpec(
        "rider_store",
        "",
        "Rider store (SQLite file, mode 0600, created if missing). Empty = no personalisation "
        "(nothing changes). When set, a rider's trip runs on the rider's model (population "
        "pseudo-counts at rider_strength plus the rider's earlier trips) and each ended trip "
        "updates the rider's row (docs/riders.md). Its directory must exist: the node does not "
        "create directories.",
        "regular file or new path in an existing directory, or empty; read-only (set at start-up)",
        read_only=True,
        check=_state_file,
    ),
    ParameterSpec(
        "rider_strength",
        1.0,
        "Pseudo-counts per CPD column of the population model in a rider's posterior: how many "
        "of the rider's own events weigh as much as the population (1 = the study's choice by "
        "nested held-out evidence, docs/riders.md).",
        "0.01 <= rider_strength <= 1000000.0; read-only (set at start-up)",
        float_range=(0.01, 1e6),
        read_only=True,
    ),
)


def _query_costs(value: Any) -> str | None:
    try:
        parse_query_costs(value)
    except ValueError as exc:
        return f"must be empty or kind=cost entries, comma-separated: {exc}"
    return None


SPECS += (
    ParameterSpec(
        "query_costs",
        "",
        "Questions the node may suggest the HMI ask the rider, with the cost of asking each in "
        "utility units, e.g. intention=0.02,wellbeing_trust=0.05 (kinds: intention, wellbeing, "
        "trust, wellbeing_trust). When a decision is open and asking one is worth more than its "
        "cost (online value of information), a Query goes out on wellbeing_trust/query. Empty = "
        "no queries (the topic is not even advertised).",
        f"empty, or kind=cost entries with each cost in [0, {MAX_QUERY_COST:g}] (at most 200 characters); "
        "read-only (set at start-up)",
        read_only=True,
        check=_query_costs,
    ),
    ParameterSpec(
        "query_min_interval_s",
        5.0,
        "Least time between two queries, by event stamp (one query per decision at most anyway).",
        "0.0 <= query_min_interval_s <= 3600.0; read-only (set at start-up)",
        float_range=(0.0, 3600.0),
        read_only=True,
    ),
)

PLANNING_PARAMETERS = (
    "planning_horizon",
    "planning_p_scooter",
    "planning_schedule",
    "planning_p_robot_yield",
    "planning_intentions",
)


def planning_from(values: dict) -> Planning:
    """The engine's look-ahead settings from (validated) parameter values."""
    return Planning(
        values["planning_horizon"],
        values["planning_p_scooter"],
        values["planning_p_robot_yield"],
        parse_schedule(values["planning_schedule"]),
        values["planning_intentions"],
    )


SPEC_BY_NAME = {spec.name: spec for spec in SPECS}
#: Parameters rclpy declares on every node; not ours, but not unknown either.
ROS_BUILTIN_PARAMETERS = ("use_sim_time", "start_type_description_service")


def check_value(name: str, value: Any) -> str | None:
    """Why ``value`` is invalid for parameter ``name``, or None when it is acceptable."""
    spec = SPEC_BY_NAME[name]
    expected = type(spec.default)
    if type(value) is not expected:
        hint = " (write e.g. 1.0, not 1)" if expected is float and isinstance(value, int) else ""
        return f"{name} must be a {spec.type_name}{hint}, got {value!r}"
    if spec.float_range is not None:
        low, high = spec.float_range
        if not (math.isfinite(value) and low <= value <= high):
            return f"{name} must be in [{low:g}, {high:g}], got {value!r}"
    if spec.int_range is not None:
        low, high = spec.int_range
        if not low <= value <= high:
            return f"{name} must be in [{low}, {high}], got {value!r}"
    if spec.check is not None:
        problem = spec.check(value)
        if problem:
            return f"{name} {problem}"
    return None
