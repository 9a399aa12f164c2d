# Parameters of the wbt_decision_support node (wbt-node). Copy this file and edit it:
#
#   wbt-node --ros-args --params-file params/scooter.yaml -r __ns:=/scooter1
#
# "/**/wbt_decision_support" matches the node in any namespace (one node per scooter).
# Doubles must be written with a decimal point (0.0, not 0): ROS parameters are typed.
# All parameters except the read-only ones (*_queue_depth, executor) can be changed at run time, e.g.
#   ros2 param set /scooter1/wbt_decision_support objective tradeoff
# an invalid value is refused with the reason and the old value is kept.
/**/wbt_decision_support:
  ros__parameters:
    # Fitted model file (YAML written by `wbt fit`; check one with `wbt model check FILE`).
    # Default: the shipped params/default_model.yaml of this installation. Relative paths are
    # relative to the node's working directory. Setting it at run time loads and validates
    # the file first (refused if invalid); if its CPDs differ (fingerprint) the belief is reset
    # to the new model's prior, otherwise the belief is kept.
    # model_file: /path/to/model.yaml

    # What the recommendation maximises:
    #   wellbeing - the rider's well-being w after the scooter's action
    #   trust     - the rider's trust t in the scooter
    #   tradeoff  - w + wO (the robot's well-being) minus yield_cost when the scooter yields
    objective: wellbeing

    # Cost C of yielding, used by the tradeoff objective only. Utility units: w and wO are on
    # [0, 1], so the range is [0.0, 2.0] (C >= 2 always recommends unyield).
    yield_cost: 0.0

    # Look-ahead (wbt_ros/engine/lookahead.py). planning_horizon = events the recommendation
    # looks ahead: 1 = the paper's myopic CIM (the default; identical numbers); H > 1 = the
    # action maximising expected utility summed over this and the next H-1 events, later
    # scooter decisions taken optimally (exact expectimax; expected_utility then carries the
    # sums). Range 1..6; about 0.35 ms per recommendation at H = 3, up to ~50 ms at H = 6
    # (benchmarks/bench_lookahead.py).
    planning_horizon: 1
    # Who acts in later events: a known schedule, comma-separated and repeated cyclically
    # ("robot,scooter" = the study's alternation); empty = random, see planning_p_scooter.
    planning_schedule: ""
    # With no schedule: probability that a later event is the scooter's (else the robot's).
    # Range [0.0, 1.0].
    planning_p_scooter: 0.5
    # Probability that the robot yields at a later robot event. Range [0.0, 1.0].
    planning_p_robot_yield: 0.5
    # Later intentions: "marginalised" (not stated; summed out) or "stated" (the rider will
    # state one before each later decision, and the plan uses it).
    planning_intentions: marginalised

    # Width, in bins, of the self-report likelihood (interaction/rider_report, 1..7): how far
    # a rider's answer may sit from the tracked state. 0.0 = exact evidence; range [0.0, 10.0].
    report_sd_bins: 0.5

    # Durable state: a snapshot at this path plus a journal at <path>.journal (docs/node.md,
    # "Checkpoints"). Empty = none. Each wake-up's inputs are journalled (one group commit) before
    # their outputs are published; a snapshot is taken when the journal reaches 1 MiB or 30 s,
    # after ~/reset and a model change; start-up loads the snapshot and replays the journal. An
    # old single-file checkpoint here is migrated. A corrupt or foreign-model snapshot or journal
    # is moved aside to <name>.bad-<UTC time> and the node starts from the prior. At run time it
    # can only be pointed at a file that does not exist yet.
    state_file: ""

    # The rider (an opaque id, no personal data: at most 64 characters from ASCII letters,
    # digits and _-.:/@+#) of every std_msgs input and of a typed event naming none. A trip's
    # rider is fixed by its first event; an event naming another rider in the trip is rejected.
    # Empty = no rider.
    rider_id: ""

    # Rider store (SQLite, mode 0600, created if missing; its directory must exist). Empty =
    # no personalisation (nothing changes). When set, a rider's trip runs on the rider's model
    # and each ended trip updates the rider's row (docs/riders.md). Read-only (set at start-up).
    rider_store: ""

    # Pseudo-counts per CPD column of the population model in a rider's posterior (1.0 = the
    # study's choice by nested held-out evidence, docs/riders.md). Range [0.01, 1000000.0].
    # Read-only (set at start-up).
    rider_strength: 1.0

    # At most one "rejected input" warning per input topic per this many seconds (0.0 = every
    # one). Rejections are always counted in /diagnostics. Range [0.0, 3600.0].
    warn_throttle_s: 1.0

    # Period of the /diagnostics status, seconds. Range [0.1, 60.0].
    diagnostics_period_s: 1.0

    # How late (by header stamp, against the node's clock) an input may arrive and still be
    # put in its place in time: the belief is rewound to before its stamp and the later events
    # re-applied (exact). Older inputs are rejected with their age. An input that does not fit
    # the protocol at its place is held this long before it is rejected. 0.0 = strict arrival
    # order. Range [0.0, 10.0]. Producers' clocks must agree with the node's well within it.
    reorder_window_s: 0.25

    # How far ahead of the node's clock an input may be stamped (s). Further ahead is rejected,
    # naming its lead ("stamped 3600.000 s after now, beyond max_future_s (0.5 s)"); within it
    # the input waits, not applied, until the clock reaches its stamp. NTP keeps hosts within
    # milliseconds to tens of milliseconds of each other: 0.5 s is ten times that. Range [0.0, 60.0].
    max_future_s: 0.5

    # A decision still open this long after its contributor 'scooter' stamp is closed with the
    # scooter action unknown (both actions weighted 1/2); WARN in /diagnostics names it.
    # 0.0 = never (a lost scooter_action then blocks every later robot event). Range [0.0, 3600.0].
    decision_timeout_s: 10.0

    # Most other road users (other_id of interaction/events) tracked at once, each with its own
    # P(wO); beyond it the least recently seen one is forgotten (logged). Range 1..1000.
    max_other_agents: 8

    # How long the node collects inputs after the first one of a wake-up before inserting them
    # as one batch (one rewind and one publish for them all; a recommendation still follows
    # every decision opening), seconds: outputs come at most this much later. 0.0 = right after
    # the messages ready now. Read-only (start-up only). Range [0.0, 0.05].
    batch_period_s: 0.005

    # History depth the input subscriptions announce (reliable, volatile, keep-all: the node's
    # reader never overwrites an input; what the middleware drops is counted in /diagnostics).
    # Read-only (start-up only). Range 1..10000.
    input_queue_depth: 1000

    # History depth of expected_utility, belief and summary (reliable, volatile). The latched
    # recommended_action always has depth 1. Read-only (start-up only). Range 1..10000.
    output_queue_depth: 1000

    # rclpy executor running the node's callbacks (wbt-node only): "events" is
    # rclpy.experimental.EventsExecutor (C++ event queue; the benchmarked default),
    # "single_threaded" is rclpy's classic SingleThreadedExecutor (lower zero-loss event rate).
    # Read-only (start-up only).
    executor: events

    # Questions the node may suggest the HMI ask the rider (wellbeing_trust/query, wbt_msgs/Query),
    # with the cost of asking each in utility units: kind=cost entries, comma-separated, kinds
    # intention, wellbeing, trust, wellbeing_trust, each cost in [0, 12], e.g.
    # "intention=0.02,wellbeing_trust=0.05". A query goes out when a decision is open and the
    # online value of information of a kind exceeds its cost (docs/node.md, "Asking the rider").
    # Empty = no queries (the topic is not advertised). Read-only (set at start-up).
    query_costs: ""

    # Least time between two queries, by event stamp, in seconds; at most one per decision
    # anyway. Range [0.0, 3600.0]. Read-only (set at start-up).
    query_min_interval_s: 5.0
