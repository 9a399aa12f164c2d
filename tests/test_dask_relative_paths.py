"""`--dask ADDRESS` with relative paths on a hand-started cluster (issue 31): a scheduler and a
worker started with `dask scheduler` / `dask worker` in another working directory, as on a
fleet's machines, and `wbt filter` / `wbt fit` run as a user types them, relative `--data`,
`--out` and `--model`.  Before issue 31 the workers resolved them in their own directory
("cannot read Parquet").
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("distributed", reason="dask.distributed (optional group 'fleet') is not installed")
pytest.importorskip("pyarrow", reason="pyarrow (optional group 'fleet') is not installed")
pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")

from wbt_ros.fitting.data.synthetic import sample_event_log  # noqa: E402
from wbt_ros.fleet.partitions import write_partition  # noqa: E402
from wbt_ros.model import load_model  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL  # noqa: E402

WBT = [sys.executable, "-m", "wbt_ros.cli"]


def _start(args: list[str], cwd, log) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", *args], cwd=cwd, stdout=log, stderr=subprocess.STDOUT, text=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and one worker in a directory of their own; yields the scheduler address."""
    elsewhere = tmp_path_factory.mktemp("cluster_cwd")
    log_path = elsewhere / "scheduler.log"
    procs = []
    with open(log_path, "w") as log:
        procs.append(
            _start(
                ["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"],
                elsewhere,
                log,
            )
        )
        deadline, address = time.monotonic() + 60, None
        while time.monotonic() < deadline and address is None:
            found = re.search(r"Scheduler at:\s+(tcp://[\d.]+:\d+)", log_path.read_text())
            address = found.group(1) if found else None
            time.sleep(0.2)
        assert address, log_path.read_text()
        with open(elsewhere / "worker.log", "w") as wlog:
            procs.append(
                _start(
                    ["distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                    elsewhere,
                    wlog,
                )
            )
            try:
                yield address
            finally:
                for proc in reversed(procs):
                    proc.terminate()
                    try:
                        proc.wait(30)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()


@pytest.fixture
def workdir(tmp_path):
    """A user's directory: logs/ with two Parquet partitions and a model file beside them."""
    model = load_model(DEFAULT_MODEL)
    rng = np.random.default_rng(3)
    for i in range(2):
        write_partition(sample_event_log(model, 20, rng, prefix=f"p{i}-"), tmp_path / "logs" / f"part{i}.parquet")
    shutil.copy(DEFAULT_MODEL, tmp_path / "model.yaml")
    return tmp_path


def _wbt(workdir, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*WBT, *args], cwd=workdir, capture_output=True, text=True, timeout=300)


def test_filter_on_a_remote_cluster_reads_and_writes_relative_paths_of_the_client(cluster, workdir):
    proc = _wbt(
        workdir, "filter", "--data", "logs", "--out", "out", "--model", "model.yaml", "--dask", cluster, "--quiet"
    )
    assert proc.returncode == 0, proc.stderr
    manifest = (workdir / "out" / "manifest.csv").read_text().splitlines()
    assert len(manifest) == 3 and manifest[1].split(",")[1] == "logs/part0.parquet"  # as the user gave it
    assert (workdir / "out" / "part-000000.parquet").is_file() and (workdir / "out" / "part-000001.parquet").is_file()


def test_fit_on_a_remote_cluster_reads_relative_data_of_the_client(cluster, workdir):
    proc = _wbt(workdir, "fit", "--data", "logs", "--out", "fitted.yaml", "--dask", cluster)
    assert proc.returncode == 0, proc.stderr
    serial = _wbt(workdir, "fit", "--data", "logs", "--out", "serial.yaml", "--dask", "serial")
    assert serial.returncode == 0, serial.stderr
    dask_text, serial_text = ((workdir / f).read_text() for f in ("fitted.yaml", "serial.yaml"))
    # the same fit and the same data listing (sha256 of the paths as given), dates and commands aside
    strip = re.compile(r"^\s*(date|command):.*$", re.M)
    assert strip.sub("", dask_text) == strip.sub("", serial_text)
