"""A command that needs an optional extra the install lacks ends with one line naming the extra.

The missing module is simulated, not uninstalled: the child process gets a ``sitecustomize``
that puts ``None`` into ``sys.modules`` for it, which makes every ``import`` of it raise
``ModuleNotFoundError`` exactly as an absent package does.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from wbt_ros.bags.replay_table import read_golden
from wbt_ros.extras import MODULE_EXTRA, missing_module_line
from wbt_ros.paths import BAG_DIR, REPO_ROOT

WBT = [sys.executable, "-m", "wbt_ros.cli"]
NODE = [sys.executable, "-m", "wbt_ros.node"]


def run_without(modules: tuple[str, ...], cmd: list[str], tmp_path: Path) -> subprocess.CompletedProcess:
    block = tmp_path / "block"
    block.mkdir(exist_ok=True)
    (block / "sitecustomize.py").write_text(
        "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in modules), encoding="utf-8"
    )
    path = os.pathsep.join([str(block), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env = dict(os.environ, PYTHONPATH=path)
    return subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)


def assert_one_line_naming(proc: subprocess.CompletedProcess, prog: str, extra: str) -> None:
    assert proc.returncode != 0, proc.stdout
    lines = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"{prog}: error: "), lines[0]
    assert f"'{extra}' extra" in lines[0] and f"wbt_ros[{extra}]" in lines[0], lines[0]


DEMO = str(BAG_DIR / "demo")


@pytest.mark.parametrize(
    "args",
    [
        ["replay", DEMO, "--live", "--wait", "1"],
        ["replay", str(BAG_DIR / "typed_trips"), "--live", "--clock", "--wait", "1"],
        ["demo"],
        ["record", "--out", "rec", "--duration", "1"],
        ["node", "status"],
        ["node", "reset"],
    ],
    ids=lambda a: " ".join(a[:1] + [x for x in a[1:] if x.startswith("--")]),
)
def test_commands_needing_rclpy_say_which_extra_in_one_line(args, tmp_path):
    proc = run_without(("rclpy",), WBT + args, tmp_path)
    assert_one_line_naming(proc, f"wbt {args[0]}", "ros")
    assert not (tmp_path / "rec").exists()


def test_the_node_without_rclpy_says_which_extra_in_one_line(tmp_path):
    proc = run_without(("rclpy",), NODE, tmp_path)
    assert_one_line_naming(proc, "wbt-node", "ros")
    assert proc.returncode == 1


def test_offline_replay_needs_no_rclpy(tmp_path):
    """The 'bags' extra alone replays offline (the numbers need no ROS graph)."""
    proc = run_without(("rclpy", "std_msgs", "rcl_interfaces"), WBT + ["replay", DEMO, "--out", "d.csv"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    golden = read_golden(BAG_DIR / "demo.golden.json")["rows"]
    assert (tmp_path / "d.csv").read_text().count("\n") == 1 + len(golden)  # header + the golden's rows


def test_replay_without_the_mcap_libraries_names_the_bags_extra(tmp_path):
    proc = run_without(("mcap", "mcap_ros2"), WBT + ["replay", DEMO], tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "wbt_ros[bags]" in proc.stderr, proc.stderr


@pytest.mark.parametrize(
    "args", [["replay", DEMO, "--plot", "trip.png"], ["plot", "inference", "--out", "f.png"]], ids=["replay", "plot"]
)
def test_figures_without_matplotlib_name_the_fit_extra_before_doing_anything(args, tmp_path):
    proc = run_without(("matplotlib",), WBT + args, tmp_path)
    assert_one_line_naming(proc, f"wbt {args[0]}", "fit")
    assert proc.stdout == "" and sorted(p.name for p in tmp_path.iterdir()) == ["block"]


@pytest.mark.parametrize("command", ["fit", "convert", "stats", "evaluate", "off-policy"])
def test_fitting_commands_without_pandas_or_scipy_name_the_fit_extra(command, tmp_path):
    args = [command, "--data", str(tmp_path / "no_data")] + (["--out", "x"] if command in ("fit", "convert") else [])
    proc = run_without(("pandas", "pgmpy", "scipy", "sklearn"), WBT + args, tmp_path)
    assert_one_line_naming(proc, f"wbt {command}", "fit")


def test_missing_module_line_maps_submodules_and_leaves_unknown_modules_alone():
    assert "'ros' extra" in missing_module_line(ModuleNotFoundError("x", name="rclpy.duration"))
    assert "'bags' extra" in missing_module_line(ModuleNotFoundError("x", name="mcap_ros2.decoder"))
    assert "wbt_msgs" in missing_module_line(ModuleNotFoundError("x", name="wbt_msgs.msg"))
    assert "'fleet' extra" in missing_module_line(ModuleNotFoundError("x", name="pyarrow.parquet"))
    assert missing_module_line(ModuleNotFoundError("x", name="wbt_ros.nothing_here")) is None
    assert missing_module_line(ModuleNotFoundError("x")) is None
    assert {MODULE_EXTRA[m] for m in ("rclpy", "std_msgs", "mcap", "matplotlib", "pandas")} == {"ros", "bags", "fit"}


def test_every_extra_named_exists_in_setup_py():
    text = (REPO_ROOT / "ros" / "wbt_ros" / "setup.py").read_text()
    assert all(f'"{extra}":' in text for extra in set(MODULE_EXTRA.values()))


@pytest.mark.parametrize(
    "args",
    [
        ["evaluate", "--data", "no_data", "--folds", "2", "--repeats", "1"],
        ["simulate", "--trips", "20", "--events", "4", "--dask", "serial", "--quiet"],
    ],
    ids=["evaluate", "simulate --dask serial"],
)
def test_a_missing_threadpoolctl_names_an_extra_in_one_line(args, tmp_path):
    """Issue 31: both ended in a traceback with [fleet,bags] (threadpoolctl came only with 'fit';
    'fleet' brings it now, and without it the line names the extra)."""
    proc = run_without(("threadpoolctl",), WBT + args, tmp_path)
    assert_one_line_naming(proc, f"wbt {args[0]}", "fit")
