"""Helpers written once (wbt_ros/files.py, wbt_ros/rcl_errors.py, fitting/paper/reported.py,
the engine's objectives) and guards that keep them that way."""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

import pytest

from wbt_ros.engine.decision import OBJECTIVES
from wbt_ros.files import atomic_path, file_sha256, write_atomic
from wbt_ros.rcl_errors import rcl_reason

REPO = Path(__file__).resolve().parents[1]


def test_file_sha256_is_hashlib_over_the_bytes_also_past_one_chunk(tmp_path):
    path = tmp_path / "data.bin"
    data = os.urandom(3 * (1 << 20) + 17)  # three full chunks and a partial one
    path.write_bytes(data)
    assert file_sha256(path) == hashlib.sha256(data).hexdigest()
    (tmp_path / "empty").write_bytes(b"")
    assert file_sha256(tmp_path / "empty") == hashlib.sha256(b"").hexdigest()


def test_write_atomic_replaces_text_or_bytes_and_leaves_no_temporary_file(tmp_path):
    target = tmp_path / "new" / "dir" / "out.json"  # missing parents are created
    write_atomic(target, "é\n")
    assert target.read_bytes() == "é\n".encode()
    write_atomic(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.json"]


def test_a_failed_atomic_write_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    target = tmp_path / "figure.png"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="writer failed"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half a fi")
            raise RuntimeError("writer failed")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure.png"]
    with pytest.raises(TypeError):
        write_atomic(target, 42)  # type: ignore[arg-type]
    assert target.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["figure.png"]


def test_model_file_and_result_writers_use_the_one_atomic_writer(tmp_path):
    from wbt_ros.bags import replay_table
    from wbt_ros.model import model_file

    assert model_file.write_atomic is write_atomic and replay_table.write_atomic is write_atomic
    (tmp_path / "x.mcap").write_bytes(b"bag")  # a bag file hashes like any file (folders differ)
    assert replay_table.file_sha256(tmp_path / "x.mcap") == file_sha256(tmp_path / "x.mcap")


@pytest.mark.parametrize(
    ("message", "reason"),
    [
        (
            "failed to initialize rcl: argument ROS_DOMAIN_ID is not a valid integer, at "
            "/tmp/rcl/src/rcl/domain_id.c:52",
            "argument ROS_DOMAIN_ID is not a valid integer",
        ),
        (
            "Failed to parse ROS arguments: Couldn't parse remap rule: 'x:='. Error: Expected lexeme type (19), got "
            "(34) at index 2, at /ws/src/rcl/rcl/src/rcl/arguments.c:380",
            "Couldn't parse remap rule: 'x:='. Error: Expected lexeme type (19), got (34) at index 2",
        ),
        ("plain message", "plain message"),
    ],
)
def test_rcl_reason_drops_rcl_prefixes_and_c_source_locations(message, reason):
    assert rcl_reason(RuntimeError(message)) == reason


def test_node_and_bag_tools_use_the_one_rcl_reason():
    for path, dots in (("wbt_ros/node/__init__.py", ".."), ("wbt_ros/ros_session.py", ".")):
        text = (REPO / path).read_text()
        assert f"from {dots}rcl_errors import rcl_reason" in text and ", at /" not in text, path


def test_the_command_line_offers_the_engines_objectives_without_importing_numpy():
    import subprocess
    import sys

    from wbt_ros import engine, objectives

    assert engine.OBJECTIVES is objectives.OBJECTIVES
    code = (
        "import sys, wbt_ros.cli as c; c.build_parser(); "
        "print(sorted(m for m in ('numpy', 'wbt_ros.engine') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", f"wbt --help imports {out.strip()} (keep parser building light)"


def test_cli_objective_choices_are_the_engines(capsys):
    import argparse

    from wbt_ros.cli.common import add_decision_arguments

    parser = argparse.ArgumentParser(prog="probe")
    add_decision_arguments(parser)
    assert "{" + ",".join(OBJECTIVES) + "}" in parser.format_help()
    assert parser.parse_args([]).objective in OBJECTIVES
    for objective in OBJECTIVES:
        assert parser.parse_args(["--objective", objective]).objective == objective
    with pytest.raises(SystemExit):
        parser.parse_args(["--objective", "comfort"])
    assert "invalid choice: 'comfort'" in capsys.readouterr().err


def test_the_papers_figures_are_written_in_one_module_only():
    """Literal copies elsewhere drift; use wbt_ros.fitting.paper.reported (PAPER_LOGLIK, PAPER_ACCURACY)."""
    from wbt_ros.fitting.paper.reported import PAPER_LOGLIK

    literals = [re.escape(f"{v:.1f}") for v in PAPER_LOGLIK.values()]
    pattern = re.compile("|".join(rf"{lit}\d*" for lit in literals))
    offenders = []
    sources = sorted((REPO / "wbt_ros").rglob("*.py")) + sorted((REPO / "wbt_ros").rglob("templates/*.md"))
    for path in sources:
        if path.relative_to(REPO).as_posix() == "wbt_ros/fitting/paper/reported.py":
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{path.relative_to(REPO)}:{n}: {line.strip()}")
    assert not offenders, "the paper's log-likelihoods copied by hand:\n" + "\n".join(offenders)


def test_the_evaluation_records_the_papers_figures_from_that_module():
    pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
    from wbt_ros.fitting.evaluation import evaluate
    from wbt_ros.fitting.paper import reported
    from wbt_ros.fitting.selection import structure_loglik

    assert structure_loglik.PAPER_LOGLIK is reported.PAPER_LOGLIK
    assert evaluate.PAPER_ACCURACY is reported.PAPER_ACCURACY
