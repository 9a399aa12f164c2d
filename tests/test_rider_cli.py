"""``wbt riders list|show|forget|export`` on a real store file."""

from __future__ import annotations

import json
import stat

import pytest

from wbt_ros.cli import main
from wbt_ros.engine import CompiledModel
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.riders import ROBOT, SCOOTER, Trip, TripStep, bins_likelihood, smooth_trip
from wbt_ros.riders.store import RiderStore


@pytest.fixture
def store_path(tmp_path):
    model = load_model(DEFAULT_MODEL)
    counts = smooth_trip(
        CompiledModel.from_model(model), Trip((TripStep(ROBOT, 1, after=bins_likelihood(4, 4)), TripStep(SCOOTER, 0)))
    ).counts
    path = tmp_path / "riders.db"
    with RiderStore(path) as store:
        store.record_trip("alice", "trip-1", counts, model)
        store.record_trip("alice", "trip-2", counts, model)
        store.record_trip("bob", "trip-9", counts, model)
    return path


def test_list_show_export_forget(store_path, tmp_path, capsys):
    assert main(["riders", "--store", str(store_path), "list"]) == 0
    out = capsys.readouterr().out
    assert "alice" in out and "bob" in out and "2 riders, 2 rows" in out
    assert main(["riders", "--store", str(store_path), "show", "alice", "--counts"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["trips"] == 2 and row["last_trip_id"] == "trip-2"
    assert sum(sum(x) for x in row["expected_counts"]["initial/w[k-1]"]) == pytest.approx(2.0)
    out_file = tmp_path / "export.json"
    assert main(["riders", "--store", str(store_path), "export", "--out", str(out_file)]) == 0
    assert stat.S_IMODE(out_file.stat().st_mode) == 0o600
    document = json.loads(out_file.read_text())
    assert [r["rider_id"] for r in document["riders"]] == ["alice", "bob"]
    assert main(["riders", "--store", str(store_path), "export", "--out", str(out_file)]) == 2  # exists, no --force
    capsys.readouterr()
    assert main(["riders", "--store", str(store_path), "forget", "alice"]) == 0
    assert "1 rows deleted" in capsys.readouterr().out
    assert main(["riders", "--store", str(store_path), "show", "alice"]) == 2
    assert "no rider alice" in capsys.readouterr().err


def test_bad_stores_and_ids_give_one_line(tmp_path, store_path, capsys):
    assert main(["riders", "--store", str(tmp_path / "absent.db"), "list"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no rider store" in err
    assert not (tmp_path / "absent.db").exists()
    assert main(["riders", "--store", str(store_path), "forget", "a b"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "only ASCII letters" in err


def test_wbt_personalise_study_on_a_tidy_log(tmp_path, capsys):
    pytest.importorskip("pandas")
    pytest.importorskip("matplotlib")
    import numpy as np

    from wbt_ros.fitting.data.event_log import write_event_log
    from wbt_ros.fitting.data.synthetic import sample_event_log

    log = tmp_path / "events.csv"
    write_event_log(sample_event_log(load_model(DEFAULT_MODEL), 20, np.random.default_rng(0)), log)
    out_json, fig = tmp_path / "study.json", tmp_path / "study.png"
    args = ["personalise", "study", "--data", str(log), "--folds", "2", "--inner-folds", "2", "--bootstrap", "20"]
    assert main(args + ["--json", str(out_json), "--figure", str(fig), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| personalised_measured |" in out and "strength chosen per outer fold" in out
    document = json.loads(out_json.read_text())
    assert document["riders"] == 20 and set(document["metrics"]) >= {"population", "persistence"}
    assert fig.exists() and fig.with_suffix(".csv").exists()
    assert main(args + ["--json", str(out_json), "--quiet"]) == 2  # exists, no --force
    assert main(args[:4] + ["--folds", "1"]) == 2


@pytest.mark.parametrize("name", ["x.csv", "x.JSONL", "x"])
def test_export_refuses_an_extension_it_does_not_write(store_path, tmp_path, name):
    """Issue 31: `--out x.csv` used to write JSON into x.csv silently."""
    import subprocess
    import sys

    out = tmp_path / name
    proc = subprocess.run(
        [sys.executable, "-m", "wbt_ros.cli", "riders", "--store", str(store_path), "export", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"wbt riders: error: --out {out}: must end in .json") and proc.stderr.count("\n") == 1
    assert not out.exists()
