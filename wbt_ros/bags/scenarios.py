"""The scenario tool: generates ``bag_replays/`` (bags, golden replays, catalogue README).

    python -m wbt_ros.bags.scenarios --out bag_replays            # write what changed
    python -m wbt_ros.bags.scenarios --out bag_replays --check    # verify, write nothing

Every bag is what ``wbt record`` would capture from a correct publisher: the node's input
topics in the root namespace (``/interaction/...``), fully qualified as rosbag2 records them.
Timing is deterministic: the first message at 2025-01-01T00:00:00Z, events 1 s apart and
the messages of one event (contributor, intention, action) 0.1 s apart, so regenerating is
byte-identical on the same machine.  On another CPU a golden's floats may differ in the last
bit (numpy's SIMD kernels); a golden equal within :mod:`.golden_compare`'s tolerance counts
as unchanged and is not rewritten.  Goldens are the offline replay (:mod:`.replay`) on the shipped default
model, with its fingerprint recorded, under the default decision settings (objective
``wellbeing``, C = 0, report sd 0.5 bins).

Catalogue:

* ``study_r{Y|U}_s{XX}_i{XX}``: the study's four-event sequence (robot, scooter, robot,
  scooter) for every model-relevant condition: the robot's action (same in both rides), the
  scooter's action in ride 1 and 2, the rider's intention before each scooter action
  (``Y`` yield, ``U`` unyield); 2 x 4 x 4 = 32 bags.
* ``fig5_{yield|unyield}_{aligned|not_aligned}``: ten consecutive scooter events with the
  action and its alignment with the stated intention fixed (the paper's Fig. 5 settings).
* ``trip_mixed``: a multi-ride trip with rider self-reports (one with trust only).
* ``rejected_inputs``: bad values and protocol errors the node rejects (and an unrelated
  topic), showing that replay rejects them the same way and carries on.
* ``demo``: the bag ``wbt demo`` replays into the node.
* ``typed_*``: the typed topic ``/interaction/events`` (``wbt_msgs/msg/InteractionEvent``)
  from three producers (planner, perception, hmi) with their own latencies: a late
  intention put in its place, duplicates and a too-old event, several other road users, a
  new trip, a stale decision closed by the timeout.  Each message has a header stamp (when
  it happened) and a log time (when the node got it).
"""

from __future__ import annotations

import argparse
import filecmp
import itertools
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from msg_adapters.inputs import INPUT_TOPICS, INTERACTION_EVENT_TYPE
from msg_adapters.typed import interaction_event_fields

from ..contract import CONTRIBUTOR, EVENTS, ROBOT_ACTION, SCOOTER_ACTION
from ..contract import RIDER_INTENTION as INTENTION
from ..contract import RIDER_REPORT as REPORT
from ..engine import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from ..model import load_model
from ..model.model_file import ModelFileError
from ..paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT
from ..timeline import StampedEvent
from .bag_writer import BagFolderWriter
from .golden_compare import goldens_match
from .mcap_io import BagError
from .replay import replay_offline
from .replay_table import json_text, read_golden

START_NS = 1_735_689_600 * 10**9  # 2025-01-01T00:00:00Z
EVENT_SPACING_NS = 1_000_000_000  # between events
MESSAGE_SPACING_NS = 100_000_000  # between the messages of one event
NAMES = {1: "yield", 0: "unyield"}
LETTER = {1: "Y", 0: "U"}

Message = tuple  # (relative topic, value): value is a str, or [wellbeing, trust] for a report


@dataclass(frozen=True)
class Scenario:
    name: str
    group: str
    description: str
    events: tuple[tuple[Message, ...], ...]  # messages grouped by event
    extra_topics: tuple[tuple[str, str], ...] = ()  # (absolute topic, type) not read by the node
    #: Typed scenes: (log time offset ns, StampedEvent with stamp as an offset ns) instead of ``events``.
    typed: tuple = ()

    @property
    def filename(self) -> str:
        """The bag folder's name (rosbag2 layout: ``NAME/NAME_0.mcap`` + ``metadata.yaml``)."""
        return self.name


def robot(action: int) -> tuple[Message, ...]:
    return ((CONTRIBUTOR, "robot"), (ROBOT_ACTION, NAMES[action]))


def scooter(action: int, intention: int | None = None) -> tuple[Message, ...]:
    msgs = [(CONTRIBUTOR, "scooter")]
    if intention is not None:
        msgs.append((INTENTION, NAMES[intention]))
    return tuple(msgs + [(SCOOTER_ACTION, NAMES[action])])


def report(wellbeing: float, trust: float) -> tuple[Message, ...]:
    """Self-report on 1..7; 0 = not reported."""
    return ((REPORT, [float(wellbeing), float(trust)]),)


def study_scenarios() -> list[Scenario]:
    out = []
    for r, (s1, s2), (i1, i2) in itertools.product(
        (1, 0), itertools.product((1, 0), repeat=2), itertools.product((1, 0), repeat=2)
    ):
        name = f"study_r{LETTER[r]}_s{LETTER[s1]}{LETTER[s2]}_i{LETTER[i1]}{LETTER[i2]}"
        desc = (
            f"robot {NAMES[r]} (both rides); scooter {NAMES[s1]} then {NAMES[s2]}; "
            f"intention {NAMES[i1]} then {NAMES[i2]}"
        )
        out.append(Scenario(name, "study", desc, (robot(r), scooter(s1, i1), robot(r), scooter(s2, i2))))
    return out


def fig5_scenarios(n_events: int = 10) -> list[Scenario]:
    out = []
    for action, aligned in itertools.product((1, 0), (True, False)):
        intention = action if aligned else 1 - action
        name = f"fig5_{NAMES[action]}_{'aligned' if aligned else 'not_aligned'}"
        desc = (
            f"{n_events} scooter events, each {NAMES[action]} with intention {NAMES[intention]} "
            f"({'aligned' if aligned else 'not aligned'}; paper Fig. 5)"
        )
        out.append(Scenario(name, "fig5", desc, tuple(scooter(action, intention) for _ in range(n_events))))
    return out


def trip_scenario() -> Scenario:
    events = (
        robot(1),
        scooter(1, 1),
        report(5.5, 6),
        robot(0),
        scooter(0),
        scooter(1, 0),
        report(0, 3),
        robot(1),
        scooter(1, 1),
    )
    return Scenario(
        "trip_mixed",
        "trip",
        "three rides: robot and scooter events, intentions sometimes "
        "unknown, a self-report after ride 1 (w 5.5, t 6) and a trust-only report (t 3)",
        events,
    )


def rejected_scenario() -> Scenario:
    events = (
        robot(1),
        ((SCOOTER_ACTION, "yield"),),  # protocol: no open decision
        ((CONTRIBUTOR, "scooter"),),
        ((INTENTION, "Yield"),),  # strict strings: wrong case
        ((INTENTION, "yield"),),
        ((INTENTION, "unyield"),),  # protocol: second intention
        ((ROBOT_ACTION, "unyield"),),  # protocol: decision open
        ((SCOOTER_ACTION, "yield"),),
        ((REPORT, [9.0, 0.0]),),  # out of range
        ((REPORT, [0.0, 0.0]),),  # reports nothing
        ((ROBOT_ACTION, " yield"),),  # whitespace
        ((CONTRIBUTOR, "bus"),),  # not a contributor
        report(2, 2),
    )
    return Scenario(
        "rejected_inputs",
        "rejections",
        "invalid values and protocol errors, each rejected "
        "with the belief unchanged, among valid events; plus an unrelated /chatter topic "
        "(skipped with a warning)",
        events,
        extra_topics=(("/chatter", "std_msgs/msg/String"),),
    )


def demo_scenario() -> Scenario:
    events = (robot(1), scooter(1, 1), robot(0), scooter(0, 1), report(4, 0), robot(1), scooter(1, 0), scooter(1, 1))
    return Scenario(
        "demo",
        "demo",
        "the `wbt demo` bag: a short trip, aligned and not aligned scooter actions, and a well-being report",
        events,
    )


MS = 1_000_000


def _typed(*items) -> tuple:
    """(log ms, stamp ms, event, producer, other_id, trip_id) -> typed scene messages."""
    return tuple(
        (log * MS, StampedEvent(stamp * MS, ev, trip, other, producer))
        for log, stamp, ev, producer, other, trip in items
    )


def typed_scenarios() -> list[Scenario]:
    C, I, R, O, A = Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction  # noqa: E741 - the scene table's shorthand

    return [
        Scenario(
            "typed_late_intention",
            "typed",
            "three producers; the HMI's intention arrives 30 ms after the "
            "planner's scooter action it precedes: put in its place, as if in order",
            (),
            typed=_typed(
                (0, 0, C("robot"), "planner", "bot1", "t1"),
                (8, 5, O(1), "perception", "bot1", "t1"),
                (1000, 1000, C("scooter"), "planner", "bot1", "t1"),
                (1025, 1020, A(1), "planner", "bot1", "t1"),
                (1040, 1010, I(0), "hmi", "", "t1"),
                (2000, 2000, C("scooter"), "planner", "bot1", "t1"),
                (2003, 2001, I(1), "hmi", "", "t1"),
                (2050, 2040, A(1), "planner", "bot1", "t1"),
                (2060, 2030, R(5.0, 6.0), "hmi", "", "t1"),
            ),
        ),
        Scenario(
            "typed_duplicates_too_old",
            "typed",
            "a repeated event (dropped as a duplicate), the same "
            "content from another producer (kept), an event 0.5 s late (older than the window: rejected) and "
            "a scooter action before its contributor (held, then fitting when the late contributor comes)",
            (),
            typed=_typed(
                (0, 0, O(1), "perception", "", ""),
                (5, 0, O(1), "perception", "", ""),
                (6, 0, O(1), "planner", "", ""),
                (1000, 500, O(0), "perception", "", ""),
                (2010, 2005, A(0), "planner", "", ""),
                (2030, 2000, C("scooter"), "planner", "", ""),
            ),
        ),
        Scenario(
            "typed_multi_agent",
            "typed",
            "three other road users (bot1, ped2, cyc3), each with its own "
            "wO; the rider's (w, t) follows every interaction",
            (),
            typed=_typed(
                (0, 0, C("robot"), "planner", "bot1", ""),
                (5, 2, O(0), "perception", "bot1", ""),
                (1000, 1000, C("robot"), "planner", "ped2", ""),
                (1004, 1002, O(1), "perception", "ped2", ""),
                (2000, 2000, C("scooter"), "planner", "bot1", ""),
                (2010, 2005, A(0), "planner", "bot1", ""),
                (3000, 3000, C("scooter"), "planner", "cyc3", ""),
                (3001, 3001, I(1), "hmi", "", ""),
                (3010, 3008, A(1), "planner", "cyc3", ""),
                (4000, 4000, C("scooter"), "planner", "ped2", ""),
            ),
        ),
        Scenario(
            "typed_trips",
            "typed",
            "trip a, then trip b starts from the prior; a late event of trip a (stamped after b began) is rejected",
            (),
            typed=_typed(
                (0, 0, O(1), "perception", "", "a"),
                (1000, 1000, C("scooter"), "planner", "", "a"),
                (1010, 1005, A(1), "planner", "", "a"),
                (2000, 2000, O(0), "perception", "", "b"),
                (2050, 2020, O(1), "perception", "", "a"),
                (3000, 3000, O(1), "perception", "", ""),
            ),
        ),
        Scenario(
            "typed_stale_decision",
            "typed",
            "a decision whose scooter action is lost: closed by the "
            "10 s decision timeout (action marginalised) when the next event arrives; robot events then "
            "accepted again",
            (),
            typed=_typed(
                (0, 0, C("scooter"), "planner", "bot1", ""),
                (1000, 1000, I(1), "hmi", "", ""),
                (5000, 5000, O(1), "perception", "bot1", ""),
                (12000, 12000, O(1), "perception", "bot1", ""),
                (13000, 13000, C("scooter"), "planner", "bot1", ""),
                (13010, 13005, A(1), "planner", "bot1", ""),
            ),
        ),
    ]


def all_scenarios() -> list[Scenario]:
    return (
        study_scenarios()
        + fig5_scenarios()
        + [trip_scenario(), rejected_scenario(), demo_scenario()]
        + typed_scenarios()
    )


def timed_messages(scenario: Scenario) -> list[tuple[int, str, object]]:
    """(log time ns, relative topic, value) for every message, in order."""
    out = []
    for k, event in enumerate(scenario.events):
        for j, (topic, value) in enumerate(event):
            out.append((START_NS + k * EVENT_SPACING_NS + j * MESSAGE_SPACING_NS, topic, value))
    return out


def write_typed_bag(scenario: Scenario, path: Path) -> Path:
    info = _info(scenario)
    with BagFolderWriter(path, custom_data={f"wbt_scenario.{k}": v for k, v in info.items()}) as writer:
        writer.add_topic("/" + EVENTS, INTERACTION_EVENT_TYPE)
        for seq, (log, se) in enumerate(scenario.typed):
            stamped = StampedEvent(START_NS + se.stamp_ns, se.event, se.trip_id, se.agent_id, se.producer)
            writer.write("/" + EVENTS, interaction_event_fields(stamped), START_NS + log, sequence=seq)
        writer.add_metadata("wbt_scenario", info)
    return path


def _info(scenario: Scenario) -> dict[str, str]:
    """What the bag is (its ``wbt_scenario`` record and, prefixed, metadata.yaml's custom_data)."""
    return {
        "name": scenario.name,
        "group": scenario.group,
        "description": scenario.description,
        "generator": "python -m wbt_ros.bags.scenarios",
    }


def write_scenario_bag(scenario: Scenario, path: Path) -> Path:
    if scenario.typed:
        return write_typed_bag(scenario, path)
    info = _info(scenario)
    with BagFolderWriter(path, custom_data={f"wbt_scenario.{k}": v for k, v in info.items()}) as writer:
        for topic, type_name in INPUT_TOPICS.items():
            writer.add_topic("/" + topic, type_name)
        for topic, type_name in scenario.extra_topics:
            writer.add_topic(topic, type_name)
        for seq, (t, topic, value) in enumerate(timed_messages(scenario)):
            msg: dict[str, object]
            if isinstance(value, list):
                msg = {"layout": {"dim": [], "data_offset": 0}, "data": value}
            else:
                msg = {"data": value}
            writer.write("/" + topic, msg, t, sequence=seq)
        for k, (topic, _) in enumerate(scenario.extra_topics):
            writer.write(topic, {"data": "hello"}, START_NS + 500_000_000 + k, sequence=0)
        writer.add_metadata("wbt_scenario", info)
    return path


def _catalogue(scenarios: list[Scenario], goldens: dict[str, dict], model_path: Path, fingerprint: str) -> str:
    lines = [
        "# bag_replays: generated bags and their golden replays",
        "",
        "Generated by `python -m wbt_ros.bags.scenarios --out bag_replays` (do not edit by hand;",
        "`--check` verifies that the committed files are what the tool and the shipped model",
        "produce). Each `NAME/` is a rosbag2 bag folder as Jazzy's `ros2 bag record -s mcap` writes",
        "it: `metadata.yaml` (version 9) and `NAME_0.mcap` (profile `ros2`, `cdr` messages, `ros2msg`",
        "schemas, per-topic offered QoS and RIHS01 type hashes, the `rosbag2` serialized-metadata",
        "record) on the node's input topics; `NAME.golden.json` is its offline replay",
        "(`wbt replay NAME --out NAME.golden.json`) on",
        f"`{model_path.as_posix()}` (model fingerprint `{fingerprint[:16]}...`), objective",
        "`wellbeing`, C = 0, report sd 0.5 bins: one row per input message with the belief means",
        "and sds, P(intention = yield), EU(unyield), EU(yield), the recommendation, what the node",
        "publishes for it, and the 6-bin marginals of w, t, wO.",
        "",
        "Names: `study_r<robot>_s<scooter ride 1><ride 2>_i<intention ride 1><ride 2>`, `Y` = yield,",
        "`U` = unyield. Timing: first message 2025-01-01T00:00:00Z, events 1 s apart, messages",
        "within an event 0.1 s apart.",
        "",
        "| bag | shows | msgs | rejected | final E[w] | final E[t] | next recommendation |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for sc in scenarios:
        rows = goldens[sc.name]["rows"]
        last = rows[-1]
        rejected = sum(1 for r in rows if r["status"] == "rejected")
        lines.append(
            f"| `{sc.filename}/` | {sc.description} | {len(rows) - 1} | {rejected} | "
            f"{last['mean_w']:.3f} | {last['mean_t']:.3f} | {last['recommendation']} |"
        )
    lines += [
        "",
        "Regenerate after the model changes: `python -m wbt_ros.bags.scenarios --out bag_replays`",
        "(then review and commit the changed goldens).",
        "",
    ]
    return "\n".join(lines)


def _same_golden(fresh: Path, committed: Path) -> bool:
    """Floats within :mod:`.golden_compare`'s tolerance, everything else exact: another CPU's
    last-bit differences are not a change worth rewriting the committed golden for."""
    try:
        return goldens_match(read_golden(fresh), read_golden(committed))
    except ValueError:  # not a golden file (or not JSON): compare bytes only
        return False


def generate(out_dir: Path, model_path: Path = DEFAULT_MODEL, check: bool = False) -> list[str]:
    """Build everything in a temp dir; copy what differs (or, with ``check``, list it)."""
    model = load_model(model_path)
    scenarios = all_scenarios()
    differing = []
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="wbt-scenarios-") as tmp_name:
        tmp = Path(tmp_name)
        goldens, fingerprint = {}, ""
        for sc in scenarios:
            bag_path = write_scenario_bag(sc, tmp / sc.filename)
            result = replay_offline(bag_path, model)
            fingerprint = result.model_fingerprint
            golden = tmp / f"{sc.name}.golden.json"
            golden.write_text(json_text(result), encoding="utf-8")
            goldens[sc.name] = read_golden(golden)
        try:
            shown_model = model_path.resolve().relative_to(REPO_ROOT)
        except ValueError:
            shown_model = Path(model_path.name)
        (tmp / "README.md").write_text(_catalogue(scenarios, goldens, shown_model, fingerprint), encoding="utf-8")
        for src in sorted(tmp.rglob("*")):
            if src.is_dir():
                continue
            rel = src.relative_to(tmp)
            dst = out_dir / rel
            if dst.exists() and filecmp.cmp(src, dst, shallow=False):
                continue
            if dst.name.endswith(".golden.json") and dst.exists() and _same_golden(src, dst):
                continue  # equal within the cross-CPU tolerance: keep the committed file
            differing.append(rel.as_posix())
            if not check:
                dst.parent.mkdir(parents=True, exist_ok=True)
                tmp_dst = dst.parent / f".{src.name}.tmp"
                shutil.copyfile(src, tmp_dst)
                tmp_dst.replace(dst)
    return differing


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m wbt_ros.bags.scenarios",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=BAG_DIR, help="output directory (default: bag_replays/)")
    p.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="model for the goldens (default: shipped)")
    p.add_argument("--check", action="store_true", help="only report files that would change; exit 1 if any")
    args = p.parse_args(argv)

    try:
        differing = generate(args.out, args.model, args.check)
    except (ModelFileError, BagError, OSError) as exc:
        print(f"scenarios: error: {exc}", file=sys.stderr)
        return 2
    verb = "differ" if args.check else "written"
    print(f"{len(differing)} file(s) {verb} in {args.out}" + (": " + ", ".join(differing) if differing else ""))
    return 1 if args.check and differing else 0


if __name__ == "__main__":
    sys.exit(main())
