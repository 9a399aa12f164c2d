"""The multi-producer bench's own arithmetic and argument checks (``benchmarks/``): what the
verdict of per-round ratios says, the layer decomposition ``--layers`` prints, and that a
malformed ``--variant`` is refused in one bounded line.  No node is started: the figures are
made up here, the functions under test are the ones the bench prints with."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import node_multi_producer  # noqa: E402
import node_multi_producer_report as report  # noqa: E402


@pytest.mark.parametrize(
    ("ratios", "says"),
    [
        ([0.9], "one round: no verdict"),
        ([0.9, 0.95, 0.99], "lower in every round"),
        ([1.01, 1.2], "higher in every round"),
        ([0.9, 1.1], "a tie"),
        ([1.0, 0.9], "a tie"),  # a round at exactly 1 does not point either way
    ],
)
def test_verdict_is_a_tie_unless_every_round_agrees(ratios: list[float], says: str) -> None:
    assert says in report.verdict(ratios)


def _run(cpu: float, callbacks: float) -> dict:
    return {"cpu_us_per_input": cpu, "callback_us_per_input": callbacks}


def test_ratios_pair_runs_of_the_same_round(capsys: pytest.CaptureFixture[str]) -> None:
    # rounds alternate: this checkout (0) then the other (1), twice
    runs = [("a", _run(200, 100)), ("b", _run(400, 100)), ("a", _run(300, 150)), ("b", _run(250, 100))]
    keys = [(0, False), (1, False), (0, False), (1, False)]
    report.print_ratios(runs, keys, ["this checkout", "main"])
    lines = capsys.readouterr().out.splitlines()
    cpu = next(line for line in lines if line.startswith("node CPU"))
    assert "per round: 0.50 1.20" in cpu and "a tie" in cpu
    cb = next(line for line in lines if line.startswith("callbacks"))
    assert "per round: 1.00 1.50" in cb


def test_layers_print_the_node_without_its_insert(capsys: pytest.CaptureFixture[str]) -> None:
    r = {
        "messages": 1000,
        "lost": 0,
        "cpu_us_per_processed": 400.0,
        "layers": {
            "timeline.insert_batch": {"count": 500, "total_ms": 120.0},
            "input_path._drain": {"count": 0, "total_ms": 0},
        },
        "threads": {"python": 0.35},
        "harness_cpu_s": 0.002,
    }
    report.print_layers(r)
    out = capsys.readouterr().out
    # 120 ms over 1000 inputs = 120 us per input; 400 - 120 = 280
    assert "without the timeline's insert: 280.0 us/input (node 400.0 less insert_batch 120.0)" in out
    assert "_drain" not in out  # a layer never called is not printed
    assert "350.0 us/input" in out  # the thread's 0.35 s over 1000 inputs
    assert "of it the harness's dump thread      2.0 us/input" in out


@pytest.mark.parametrize("bad", ["batch_period_s", "batch_period_s:=", ":=1", "a b:=1", "x:=1,y", "y" * 10_000])
def test_a_malformed_variant_is_one_bounded_line(bad: str) -> None:
    with pytest.raises(SystemExit) as exc:
        node_multi_producer._variant_params(bad)
    line = str(exc.value)
    assert "\n" not in line and len(line) < 200 and "expected NAME:=VALUE" in line


def test_a_variant_is_the_node_parameters_it_names() -> None:
    got = node_multi_producer._variant_params(" batch_period_s:=0.0 , executor:=single_threaded,")
    assert got == ("batch_period_s:=0.0", "executor:=single_threaded")


def test_floor_ratios_divide_each_round_by_its_own_floor(capsys: pytest.CaptureFixture[str]) -> None:
    runs = [("a", _run(300, 0)), ("b", _run(400, 0)), ("a", _run(240, 0)), ("b", _run(320, 0))]
    keys = [(0, False), (1, False), (0, False), (1, False)]
    report.print_floor_ratios(runs, keys, ["this checkout", "main"], [100.0, 80.0])
    out = capsys.readouterr().out
    assert "receive floor per round (us per message): 100 80" in out
    assert "this checkout (typed), per round: 3.00 3.00" in out  # 300/100, 240/80
    assert "main (typed), per round: 4.00 4.00" in out


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_trace_counts_module_and_package_boundaries_up_to_publish(tmp_path: Path) -> None:
    """bench_trace's hook on a made-up tree: node.cb calls node.helper (a module boundary in one
    package), engine.core (a package boundary) and back, then rclpy's publish (one more); the
    standard library in between is transparent and nothing after publish counts."""
    import importlib.util

    import bench_trace

    root = tmp_path / "tree"
    _write(root / "wbt_ros" / "__init__.py", "")
    _write(root / "wbt_ros" / "node" / "__init__.py", "")
    _write(root / "wbt_ros" / "engine" / "__init__.py", "")
    _write(root / "wbt_ros" / "engine" / "core.py", "def step(x):\n    return sorted([x, 1])[0]\n")
    _write(root / "wbt_ros" / "node" / "helper.py", "def double(x):\n    return 2 * x\n")
    _write(root / "rclpy" / "publisher.py", "def publish(msg):\n    return msg\n")
    _write(
        root / "wbt_ros" / "node" / "path.py",
        "def on_event(helper, core, publisher, x):\n"
        "    y = core.step(helper.double(x))\n"
        "    publisher.publish(y)\n"
        "    return helper.double(y)  # after publish: not counted\n",
    )

    def load(rel: str):
        spec = importlib.util.spec_from_file_location(rel.replace("/", "."), root / f"{rel}.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    path, helper, core, publisher = (
        load(r) for r in ("wbt_ros/node/path", "wbt_ros/node/helper", "wbt_ros/engine/core", "rclpy/publisher")
    )
    trace = bench_trace.Trace(root)
    trace.state = "waiting"
    sys.setprofile(trace.hook)
    try:
        path.on_event(helper, core, publisher, 3)
    finally:
        sys.setprofile(None)
    assert trace.state == "done"
    # path -> helper -> path (2 module boundaries, same package), path -> core -> path (2, both
    # package boundaries), path -> rclpy (1, a package boundary)
    assert (trace.modules, trace.packages) == (5, 3)
    assert trace.sequence == ["wbt_ros.node", "wbt_ros.engine", "wbt_ros.node", "rclpy"]


def test_callback_samples_are_written_once_and_read_back_with_percentiles(tmp_path: Path) -> None:
    """timed_node's dump thread appends each sample once; callback_figures gives the counts,
    totals and percentiles of everything appended (nearest rank below), in the bench's process."""
    import threading
    import time

    import timed_node

    path = str(tmp_path / "callbacks.json")
    times: dict[str, list[int]] = {"on_event": [], "on_event:wall": []}
    threading.Thread(target=timed_node._dump, args=(path, times), daemon=True).start()
    for k in range(1, 101):  # 1..100 µs, in two halves a dump apart
        times["on_event"].append(k * 1000)
        times["on_event:wall"].append(k * 2000)
        if k == 50:
            time.sleep(0.7)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        got = timed_node.callback_figures(path)
        if got and got["callbacks"]["on_event"]["count"] == 100:
            break
        time.sleep(0.1)
    c = got["callbacks"]["on_event"]
    assert c["count"] == 100 and c["total_ms"] == sum(range(1, 101)) / 1000
    assert (c["p50_us"], c["p99_us"], c["wall_p99_us"]) == (51.0, 100.0, 200.0)
    assert (tmp_path / "callbacks.json.on_event.q").stat().st_size == 100 * 8  # each sample once
    assert got["harness_cpu_s"] >= 0.0
