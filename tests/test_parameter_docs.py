"""The node's parameters are documented three times: ``wbt_ros/node/parameters.py`` (the table the
node's descriptors and checks are built from), the commented ``params/scooter.yaml`` users copy,
and the parameter table in ``docs/node.md``.  These tests keep the three in agreement: names, types, defaults, ranges,
choices and the read-only flag.  The code is the reference; fix the document a test names.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from wbt_ros.node.parameters import SPEC_BY_NAME, SPECS, ParameterSpec

REPO = Path(__file__).resolve().parents[1]
PARAMS_FILE = REPO / "params" / "scooter.yaml"
NODE_DOC = REPO / "docs" / "node.md"
SECTION = "/**/wbt_decision_support"
#: Documented but deliberately commented out in scooter.yaml: the default is this installation's path.
COMMENTED_OUT = {"model_file"}
TABLE_HEADER = "| parameter | type, default | range | run time | meaning |"


def _choices(spec: ParameterSpec) -> list[str]:
    """Allowed values of a string parameter, from its constraints text ("one of: a, b; ...")."""
    m = re.match(r"one of: ([^;]+)", spec.constraints)
    return [c.strip() for c in m.group(1).split(",")] if m else []


def _yaml_blocks() -> dict[str, tuple[str, str | None]]:
    """Parameter name -> (its comment block, its value text or None when commented out)."""
    lines = PARAMS_FILE.read_text(encoding="utf-8").splitlines()
    start = lines.index("  ros__parameters:") + 1
    blocks: dict[str, tuple[str, str | None]] = {}
    comment: list[str] = []
    for line in lines[start:]:
        active = re.match(r"^    (\w+):(.*)$", line)
        disabled = re.match(r"^    # (\w+): (\S.*)$", line)
        if active:
            blocks[active.group(1)] = ("\n".join(comment), active.group(2).strip())
            comment = []
        elif disabled and disabled.group(1) in SPEC_BY_NAME:
            blocks[disabled.group(1)] = ("\n".join(comment), None)
            comment = []
        elif line.strip().startswith("#"):
            comment.append(line.strip().lstrip("# "))
        elif not line.strip():
            continue
        else:
            pytest.fail(f"{PARAMS_FILE}: unexpected line in ros__parameters: {line!r}")
    return blocks


def _fmt_range(spec: ParameterSpec) -> str | None:
    if spec.float_range is not None:
        return f"[{spec.float_range[0]!r}, {spec.float_range[1]!r}]"
    if spec.int_range is not None:
        return f"{spec.int_range[0]}..{spec.int_range[1]}"
    return None


def test_params_file_sets_every_parameter_to_its_default():
    doc = yaml.safe_load(PARAMS_FILE.read_text(encoding="utf-8"))
    assert list(doc) == [SECTION], f"{PARAMS_FILE}: one section {SECTION!r} expected"
    values = doc[SECTION]["ros__parameters"]
    blocks = _yaml_blocks()
    assert set(blocks) == set(SPEC_BY_NAME), (
        f"{PARAMS_FILE} documents {sorted(blocks)}, parameters.py declares {sorted(SPEC_BY_NAME)}"
    )
    assert set(values) == set(SPEC_BY_NAME) - COMMENTED_OUT
    for name, value in values.items():
        default = SPEC_BY_NAME[name].default
        assert type(value) is type(default) and value == default, (
            f"{PARAMS_FILE}: {name}: {value!r} ({type(value).__name__}), parameters.py default {default!r}"
        )


def test_params_file_comments_state_each_range_choice_and_read_only_flag():
    blocks = _yaml_blocks()
    problems = []
    for spec in SPECS:
        comment, _ = blocks[spec.name]
        flat = " ".join(comment.split())
        wanted = _fmt_range(spec)
        if wanted and wanted not in flat:
            problems.append(f"{spec.name}: range {wanted} not in its comment")
        problems += [f"{spec.name}: choice {c!r} not in its comment" for c in _choices(spec) if c not in flat]
        if spec.read_only != ("Read-only" in flat):
            problems.append(f"{spec.name}: comment {'lacks' if spec.read_only else 'has'} 'Read-only'")
    assert not problems, f"{PARAMS_FILE} vs wbt_ros/node/parameters.py:\n" + "\n".join(problems)


def _doc_rows() -> dict[str, list[str]]:
    lines = NODE_DOC.read_text(encoding="utf-8").splitlines()
    assert TABLE_HEADER in lines, f"docs/node.md: the parameter table (header {TABLE_HEADER!r}) is gone"
    rows: dict[str, list[str]] = {}
    for line in lines[lines.index(TABLE_HEADER) + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        name = re.fullmatch(r"`(\w+)`", cells[0])
        assert name and len(cells) == 5, f"docs/node.md parameter table: cannot read row {line!r}"
        rows[name.group(1)] = cells[1:]
    return rows


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", text)]


def test_node_doc_table_lists_every_parameter_with_its_type_default_range_and_flag():
    rows = _doc_rows()
    missing, extra = set(SPEC_BY_NAME) - set(rows), set(rows) - set(SPEC_BY_NAME)
    assert not missing and not extra, (
        f"docs/node.md parameter table: missing {sorted(missing)}, not in parameters.py {sorted(extra)}"
    )
    problems = []
    for spec in SPECS:
        type_default, range_text, run_time, _meaning = rows[spec.name]
        type_name, _, default_text = type_default.partition(", ")
        if type_name != spec.type_name:
            problems.append(f"{spec.name}: type {type_name!r}, parameters.py {spec.type_name!r}")
        literal = re.fullmatch(r"`([^`]*)`", default_text)
        if spec.name not in COMMENTED_OUT:
            shown = yaml.safe_load(literal.group(1)) if literal else None
            if not literal or shown != spec.default or type(shown) is not type(spec.default):
                problems.append(f"{spec.name}: default {default_text!r}, parameters.py {spec.default!r}")
        bounds = spec.float_range or spec.int_range
        if bounds is not None and _numbers(range_text) != [float(b) for b in bounds]:
            problems.append(f"{spec.name}: range {range_text!r}, parameters.py {bounds}")
        choices = _choices(spec)
        if choices and sorted(re.findall(r"`(\w+)`", range_text)) != sorted(choices):
            problems.append(f"{spec.name}: choices {range_text!r}, parameters.py {choices}")
        if spec.read_only != (run_time == "read-only"):
            problems.append(f"{spec.name}: run time {run_time!r} but read_only={spec.read_only}")
    assert not problems, "docs/node.md parameter table vs wbt_ros/node/parameters.py:\n" + "\n".join(problems)
