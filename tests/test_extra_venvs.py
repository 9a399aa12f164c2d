"""Each extra alone, as a user installs it (issue 31): one venv per extra outside the tree,
``pip install 'CHECKOUT[EXTRA]'`` from a copy of the tracked files (dependencies resolved by
pip, nothing else installed), then the commands that extra promises, as a user types them.

* ``fleet``: ``wbt filter`` on Parquet partitions and ``wbt simulate --dask serial`` run;
  ``wbt evaluate`` / ``wbt fit`` end in one line naming the ``fit`` extra.
* ``fit``: ``wbt fit`` and ``wbt evaluate`` on a tidy log run; ``wbt filter`` ends in one line
  naming the ``fleet`` extra.
* ``bags``: offline ``wbt replay`` runs; ``--live`` names ``ros``, ``--plot`` names ``fit``.

Minutes (three venvs, pip installs from the cache): gated like tests/test_installed_wheel.py,
runs when CI=true (``.ci/run``) or WBT_WHEEL_TEST=1, else skipped with that reason.
Measured cost: 7 min 13 s at load ~18 on 2 cores (docs/contributing.md, "Tests, lint and CI").
"""

from __future__ import annotations

import os
import shutil
import subprocess
import venv
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.wheel, pytest.mark.slow]
if not (os.environ.get("CI") == "true" or os.environ.get("WBT_WHEEL_TEST") == "1"):
    pytest.skip("builds a venv per extra (minutes): runs with CI=true or WBT_WHEEL_TEST=1", allow_module_level=True)
pd = pytest.importorskip("pandas", reason="the test writes its input logs with pandas (the 'fit' extra)")


def _env() -> dict[str, str]:
    """No PYTHONPATH and no venv leaking in from the test run: only the fresh install counts."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}


def _run(cmd, cwd, timeout=900) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=_env())


def _ok(cmd, cwd, timeout=900) -> subprocess.CompletedProcess:
    proc = _run(cmd, cwd, timeout)
    assert proc.returncode == 0, f"{cmd}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"
    return proc


def _names_extra(proc: subprocess.CompletedProcess, extra: str) -> None:
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert f"pip install 'wbt_ros[{extra}]'" in proc.stderr, proc.stderr


@pytest.fixture(scope="module")
def checkout(tmp_path_factory) -> Path:
    """A copy of the tracked files, outside the repository (nothing else to fall back on)."""
    work = tmp_path_factory.mktemp("extra_venvs").resolve()
    assert REPO_ROOT not in work.parents
    tracked = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO_ROOT,
        capture_output=True,
        check=True,
    ).stdout
    src = work / "src"
    for name in filter(None, tracked.decode().split("\0")):
        here = REPO_ROOT / name
        if here.is_symlink() or here.is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            if here.is_symlink():  # ros/wbt_ros/ links to the root's folders
                os.symlink(os.readlink(here), src / name)
            else:
                shutil.copy2(here, src / name)
    return src


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """A tidy log (CSV) and the same log as two Parquet partitions, sampled from the model."""
    import numpy as np

    from wbt_ros.fitting.data.event_log import write_event_log
    from wbt_ros.fitting.data.synthetic import sample_event_log
    from wbt_ros.fleet.partitions import write_partition
    from wbt_ros.model import load_model
    from wbt_ros.paths import DEFAULT_MODEL

    pytest.importorskip("pyarrow", reason="the test writes Parquet partitions (the 'fleet' extra)")
    root = tmp_path_factory.mktemp("extra_inputs")
    rng = np.random.default_rng(5)
    model = load_model(DEFAULT_MODEL)
    parts = [sample_event_log(model, 20, rng, prefix=f"p{i}-") for i in range(2)]
    for i, df in enumerate(parts):
        write_partition(df, root / "logs" / f"part{i}.parquet")
    write_event_log(pd.concat(parts, ignore_index=True), root / "log.csv")
    return root


def _venv(checkout: Path, extra: str) -> Path:
    """A fresh venv with ``CHECKOUT[extra]``; its bin directory."""
    env_dir = checkout.parent / f"venv-{extra}"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    # --no-compile: no .pyc written for the dependencies (less CPU; they compile on first import)
    pip = [py, "-m", "pip", "install", "--disable-pip-version-check", "-q", "--no-compile"]
    _ok([*pip, f"{checkout}[{extra}]"], checkout.parent)
    return env_dir / "bin"


def test_fleet_alone_runs_filter_and_simulate_and_names_fit_for_the_rest(checkout, inputs):
    wbt = _venv(checkout, "fleet") / "wbt"
    out = inputs / "filtered"
    _ok([wbt, "filter", "--data", "logs", "--out", out, "--quiet"], inputs)
    assert (out / "manifest.csv").read_text().count("\n") == 3
    sim = _ok([wbt, "simulate", "--trips", "40", "--events", "4", "--dask", "serial", "--quiet"], inputs)
    assert "policies x 40 trips" in sim.stdout
    _names_extra(_run([wbt, "evaluate", "--data", "log.csv", "--folds", "2", "--repeats", "1"], inputs), "fit")
    _names_extra(_run([wbt, "fit", "--data", "log.csv", "--out", "m.yaml"], inputs), "fit")


def test_fit_alone_fits_and_evaluates_and_names_fleet_for_dask(checkout, inputs, tmp_path):
    wbt = _venv(checkout, "fit") / "wbt"
    _ok([wbt, "fit", "--data", "log.csv", "--out", tmp_path / "m.yaml"], inputs)
    evaluated = _ok(
        [wbt, "evaluate", "--data", "log.csv", "--folds", "2", "--repeats", "1", "--no-baselines", "--quiet"], inputs
    )
    assert evaluated.stdout.strip()
    _names_extra(_run([wbt, "filter", "--data", "logs", "--out", tmp_path / "f", "--quiet"], inputs), "fleet")


def test_bags_alone_replays_offline_and_names_ros_and_fit(checkout, inputs, tmp_path):
    wbt = _venv(checkout, "bags") / "wbt"
    replay = _ok([wbt, "replay", checkout / "bag_replays" / "demo", "--out", tmp_path / "demo.csv"], inputs)
    assert "19 input messages" in replay.stdout and (tmp_path / "demo.csv").is_file()
    _names_extra(_run([wbt, "replay", checkout / "bag_replays" / "demo", "--live"], inputs), "ros")
    _names_extra(_run([wbt, "replay", checkout / "bag_replays" / "demo", "--plot", tmp_path / "t.png"], inputs), "fit")
