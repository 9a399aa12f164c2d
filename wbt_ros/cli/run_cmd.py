"""``wbt run``: a built-in event sequence (or one given on the command line) through the engine."""

from __future__ import annotations

import argparse

from . import CLIError
from .common import add_decision_arguments, add_model_argument

HELP = "run an event sequence through the engine and print belief and recommendation per event"
DESCRIPTION = (
    HELP
    + """.

Events (default: the study's robot, scooter, robot, scooter sequence):
  robot:yield  robot:unyield          the robot acts (O-DBN step)
  scooter:yield  scooter:unyield      the scooter acts, intention unknown (R-DBN step)
  scooter:yield/intent=unyield        the scooter acts after the rider stated an intention
  report:w=5.5,t=6                    a rider self-report on 1..7
"""
)

DEFAULT_SEQUENCE = [
    "robot:yield",
    "scooter:yield/intent=yield",
    "robot:yield",
    "scooter:unyield/intent=yield",
    "robot:unyield",
    "scooter:unyield",
]
ACTION = {"yield": 1, "unyield": 0}


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_model_argument(p)
    add_decision_arguments(p)
    p.add_argument("events", nargs="*", default=DEFAULT_SEQUENCE, help="event specs (see above)")
    p.formatter_class = argparse.RawDescriptionHelpFormatter


def parse_event(spec: str):
    # imported on use: keeps numpy out of `wbt --help`
    from ..engine import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
    from ..engine.events import Event

    kind, _, rest = spec.partition(":")
    try:
        if kind == "robot":
            return [Contributor("robot"), RobotAction(ACTION[rest])]
        if kind == "scooter":
            action, _, intent = rest.partition("/intent=")
            out: list[Event] = [Contributor("scooter")]
            if intent:
                out.append(RiderIntention(ACTION[intent]))
            return out + [ScooterAction(ACTION[action])]
        if kind == "report":
            vals = dict(kv.split("=", 1) for kv in rest.split(","))
            return [
                RiderReport(
                    wellbeing=float(vals["w"]) if "w" in vals else None, trust=float(vals["t"]) if "t" in vals else None
                )
            ]
    except (KeyError, ValueError):
        pass
    raise CLIError(f"cannot parse event {spec!r} (see wbt run --help)")


def run(args) -> int:
    # imported on use: keeps numpy out of `wbt --help`
    from ..engine import BeliefTracker, EventRejected
    from ..model import load_model

    tracker = BeliefTracker(load_model(args.model), args.objective, args.yield_cost)
    print(f"model: {args.model}\nobjective: {args.objective}  yield_cost: {args.yield_cost:g}\n")
    header = (
        f"{'#':>2}  {'event':<28} {'E[w]':>5} {'sd':>5} {'E[t]':>5} {'sd':>5} {'E[wO]':>5} "
        f"{'P(i=y)':>6}  {'EU(unyield)':>11} {'EU(yield)':>9}  recommend"
    )
    print(header)
    print("-" * len(header))

    def row(n, label):
        s, r = tracker.summary(), tracker.recommend()
        print(
            f"{n:>2}  {label:<28} {s.mean_w:5.3f} {s.sd_w:5.3f} {s.mean_t:5.3f} {s.sd_t:5.3f} "
            f"{s.mean_wo:5.3f} {s.p_intention_yield:6.3f}  {r.expected_utility[0]:11.4f} "
            f"{r.expected_utility[1]:9.4f}  {r.action_name}"
        )

    row(0, "(prior)")
    for n, spec in enumerate(args.events, 1):
        for ev in parse_event(spec):
            try:
                tracker.apply(ev)
            except EventRejected as exc:
                raise CLIError(f"event {n} {spec!r}: rejected: {exc}") from None
        row(n, spec)
    return 0
