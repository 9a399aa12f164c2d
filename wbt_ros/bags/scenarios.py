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

from ..paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT

START_NS = 1_735_689_600 * 10**9        # 2025-01-01T00:00:00Z
EVENT_SPACING_NS = 1_000_000_000        # between events
MESSAGE_SPACING_NS = 100_000_000        # between the messages of one event
NAMES = {1: "yield", 0: "unyield"}
LETTER = {1: "Y", 0: "U"}
CONTRIBUTOR = "interaction/contributor"
ROBOT_ACTION = "interaction/robot_action"
INTENTION = "interaction/rider_intention"
SCOOTER_ACTION = "interaction/scooter_action"
REPORT = "interaction/rider_report"

Message = tuple  # (relative topic, value): value is a str, or [wellbeing, trust] for a report


@dataclass(frozen=True)
class Scenario:
    name: str
    group: str
    description: str
    events: tuple[tuple[Message, ...], ...]  # messages grouped by event
    extra_topics: tuple[tuple[str, str], ...] = ()  # (absolute topic, type) not read by the node

    @property
    def filename(self) -> str:
        return f"{self.name}.mcap"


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
    for r, (s1, s2), (i1, i2) in itertools.product((1, 0), itertools.product((1, 0), repeat=2),
                                                  itertools.product((1, 0), repeat=2)):
        name = f"study_r{LETTER[r]}_s{LETTER[s1]}{LETTER[s2]}_i{LETTER[i1]}{LETTER[i2]}"
        desc = (f"robot {NAMES[r]} (both rides); scooter {NAMES[s1]} then {NAMES[s2]}; "
                f"intention {NAMES[i1]} then {NAMES[i2]}")
        out.append(Scenario(name, "study", desc, (robot(r), scooter(s1, i1), robot(r), scooter(s2, i2))))
    return out


def fig5_scenarios(n_events: int = 10) -> list[Scenario]:
    out = []
    for action, aligned in itertools.product((1, 0), (True, False)):
        intention = action if aligned else 1 - action
        name = f"fig5_{NAMES[action]}_{'aligned' if aligned else 'not_aligned'}"
        desc = (f"{n_events} scooter events, each {NAMES[action]} with intention {NAMES[intention]} "
                f"({'aligned' if aligned else 'not aligned'}; paper Fig. 5)")
        out.append(Scenario(name, "fig5", desc, tuple(scooter(action, intention) for _ in range(n_events))))
    return out


def trip_scenario() -> Scenario:
    events = (robot(1), scooter(1, 1), report(5.5, 6), robot(0), scooter(0), scooter(1, 0), report(0, 3),
              robot(1), scooter(1, 1))
    return Scenario("trip_mixed", "trip", "three rides: robot and scooter events, intentions sometimes "
                    "unknown, a self-report after ride 1 (w 5.5, t 6) and a trust-only report (t 3)", events)


def rejected_scenario() -> Scenario:
    events = (
        robot(1),
        ((SCOOTER_ACTION, "yield"),),                   # protocol: no open decision
        ((CONTRIBUTOR, "scooter"),),
        ((INTENTION, "Yield"),),                         # strict strings: wrong case
        ((INTENTION, "yield"),),
        ((INTENTION, "unyield"),),                       # protocol: second intention
        ((ROBOT_ACTION, "unyield"),),                    # protocol: decision open
        ((SCOOTER_ACTION, "yield"),),
        ((REPORT, [9.0, 0.0]),),                          # out of range
        ((REPORT, [0.0, 0.0]),),                          # reports nothing
        ((ROBOT_ACTION, " yield"),),                     # whitespace
        ((CONTRIBUTOR, "bus"),),                          # not a contributor
        report(2, 2),
    )
    return Scenario("rejected_inputs", "rejections", "invalid values and protocol errors, each rejected "
                    "with the belief unchanged, among valid events; plus an unrelated /chatter topic "
                    "(skipped with a warning)", events, extra_topics=(("/chatter", "std_msgs/msg/String"),))


def demo_scenario() -> Scenario:
    events = (robot(1), scooter(1, 1), robot(0), scooter(0, 1), report(4, 0), robot(1), scooter(1, 0),
              scooter(1, 1))
    return Scenario("demo", "demo", "the `wbt demo` bag: a short trip, aligned and not aligned scooter "
                    "actions, and a well-being report", events)


def all_scenarios() -> list[Scenario]:
    return study_scenarios() + fig5_scenarios() + [trip_scenario(), rejected_scenario(), demo_scenario()]


def timed_messages(scenario: Scenario) -> list[tuple[int, str, object]]:
    """(log time ns, relative topic, value) for every message, in order."""
    out = []
    for k, event in enumerate(scenario.events):
        for j, (topic, value) in enumerate(event):
            out.append((START_NS + k * EVENT_SPACING_NS + j * MESSAGE_SPACING_NS, topic, value))
    return out


def write_scenario_bag(scenario: Scenario, path: Path) -> Path:
    from msg_adapters.inputs import INPUT_TOPICS

    from .mcap_io import BagWriter

    with BagWriter(path) as writer:
        for topic, type_name in INPUT_TOPICS.items():
            writer.add_topic("/" + topic, type_name)
        for topic, type_name in scenario.extra_topics:
            writer.add_topic(topic, type_name)
        for seq, (t, topic, value) in enumerate(timed_messages(scenario)):
            if isinstance(value, list):
                msg = {"layout": {"dim": [], "data_offset": 0}, "data": value}
            else:
                msg = {"data": value}
            writer.write("/" + topic, msg, t, sequence=seq)
        for k, (topic, _) in enumerate(scenario.extra_topics):
            writer.write(topic, {"data": "hello"}, START_NS + 500_000_000 + k, sequence=0)
        writer.add_metadata("wbt_scenario", {"name": scenario.name, "group": scenario.group,
                                             "description": scenario.description,
                                             "generator": "python -m wbt_ros.bags.scenarios"})
    return path


def _catalogue(scenarios: list[Scenario], goldens: dict[str, dict], model_path: Path, fingerprint: str) -> str:
    lines = [
        "# bag_replays: generated bags and their golden replays",
        "",
        "Generated by `python -m wbt_ros.bags.scenarios --out bag_replays` (do not edit by hand;",
        "`--check` verifies that the committed files are what the tool and the shipped model",
        "produce). Each `NAME.mcap` is a rosbag2-compatible MCAP file (profile `ros2`, `cdr`",
        "messages, `ros2msg` schemas) on the node's input topics; `NAME.golden.json` is its",
        "offline replay (`wbt replay NAME.mcap --out NAME.golden.json`) on",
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
        lines.append(f"| `{sc.filename}` | {sc.description} | {len(rows) - 1} | {rejected} | "
                     f"{last['mean_w']:.3f} | {last['mean_t']:.3f} | {last['recommendation']} |")
    lines += ["", "Regenerate after the model changes: `python -m wbt_ros.bags.scenarios --out bag_replays`",
              "(then review and commit the changed goldens).", ""]
    return "\n".join(lines)


def _same_golden(fresh: Path, committed: Path) -> bool:
    """Floats within :mod:`.golden_compare`'s tolerance, everything else exact: another CPU's
    last-bit differences are not a change worth rewriting the committed golden for."""
    from .golden_compare import goldens_match
    from .replay_table import read_golden

    try:
        return goldens_match(read_golden(fresh), read_golden(committed))
    except ValueError:  # not a golden file (or not JSON): compare bytes only
        return False


def generate(out_dir: Path, model_path: Path = DEFAULT_MODEL, check: bool = False) -> list[str]:
    """Build everything in a temp dir; copy what differs (or, with ``check``, list it)."""
    from ..model import load_model
    from .replay import replay_offline
    from .replay_table import json_text, read_golden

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
        for src in sorted(tmp.iterdir()):
            dst = out_dir / src.name
            if dst.exists() and filecmp.cmp(src, dst, shallow=False):
                continue
            if dst.name.endswith(".golden.json") and dst.exists() and _same_golden(src, dst):
                continue  # equal within the cross-CPU tolerance: keep the committed file
            differing.append(src.name)
            if not check:
                tmp_dst = out_dir / f".{src.name}.tmp"
                shutil.copyfile(src, tmp_dst)
                tmp_dst.replace(dst)
    return differing


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m wbt_ros.bags.scenarios", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=BAG_DIR, help="output directory (default: bag_replays/)")
    p.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="model for the goldens (default: shipped)")
    p.add_argument("--check", action="store_true", help="only report files that would change; exit 1 if any")
    args = p.parse_args(argv)
    from ..model.model_file import ModelFileError
    from .mcap_io import BagError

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
