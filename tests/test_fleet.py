"""Fleet scale on Dask (wbt_ros/fleet, ``--dask``): every command on a LocalCluster of 2 workers
equals its serial run -- bit for bit where docs/fitting.md ("Fleet scale on Dask") says so, to
the documented tolerance where it says that.

One LocalCluster (2 workers, threads in this process: starts in about a second) serves the
module; the commands reach it by its address, as they would reach a fleet's scheduler.  One
test starts the machine-sized LocalCluster of worker processes (``--dask`` with no address).
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("distributed", reason="dask.distributed (optional group 'fleet') is not installed")
pytest.importorskip("pyarrow", reason="pyarrow (optional group 'fleet') is not installed")
pytest.importorskip("pgmpy", reason="pgmpy (optional group 'fit') is not installed")
pd = pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")

from wbt_ros.cli import main  # noqa: E402
from wbt_ros.fitting.data.batch_log import filter_log  # noqa: E402
from wbt_ros.fitting.data.event_log import EventLogError, validate_events, write_event_log  # noqa: E402
from wbt_ros.fitting.data.synthetic import sample_event_log  # noqa: E402
from wbt_ros.fitting.estimators.fit import fit_model  # noqa: E402
from wbt_ros.fleet.cluster import fleet_client  # noqa: E402
from wbt_ros.fleet.fit import fit_fleet  # noqa: E402
from wbt_ros.fleet.partitions import (  # noqa: E402
    Partition,
    PartitionError,
    find_partitions,
    normalise_events,
    read_partition,
    write_partition,
)
from wbt_ros.fleet.seeds import block_seed  # noqa: E402
from wbt_ros.fleet.simulate import SimulationBlock, simulate_block, simulate_fleet  # noqa: E402
from wbt_ros.model import load_model  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL, REPO_ROOT  # noqa: E402
from wbt_ros.simulation import Contributors, SimulationConfig  # noqa: E402
from wbt_ros.simulation.run import interval, simulate_trips  # noqa: E402

pytestmark = [pytest.mark.fit, pytest.mark.slow]

MODEL = load_model(DEFAULT_MODEL)


@pytest.fixture(scope="module")
def client():
    with fleet_client(workers=2, processes=False) as c:
        yield c


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """6 partitions (2 scooters x 3 days; Parquet and CSV) of a log sampled from the model,
    with gaps (unmeasured answers, unstated intentions) so every fitting rule is exercised."""
    root = tmp_path_factory.mktemp("fleet")
    rng = np.random.default_rng(7)
    frames = []
    for s in range(2):
        for d in range(3):
            df = sample_event_log(MODEL, 40 + 10 * d, rng, prefix=f"s{s}d{d}-", validate=False)
            gaps = rng.random(len(df)) < 0.1
            df.loc[gaps, "wellbeing"] = np.nan
            df.loc[rng.random(len(df)) < 0.1, "intention"] = pd.NA
            frames.append(df)
            write_partition(df, root / "logs" / f"scooter=s{s}" / f"day={d}.{'csv' if d == 2 else 'parquet'}")
    whole = pd.concat(frames, ignore_index=True)
    write_event_log(whole, root / "whole.csv")
    return root, whole


def _same_cpds(a, b) -> bool:
    return all(np.array_equal(a.cpds[s][v], b.cpds[s][v]) for s in a.cpds for v in a.cpds[s])


# -- partitions ---------------------------------------------------------------------------------


def test_partitions_are_found_in_path_order_by_directory_glob_and_file(fleet, tmp_path):
    root, _ = fleet
    found = find_partitions(root / "logs")
    assert [p.kind for p in found] == ["parquet", "parquet", "csv"] * 2
    assert [p.path for p in found] == sorted(p.path for p in found)
    assert find_partitions(str(root / "logs" / "**" / "*.csv")) == [p for p in found if p.kind == "csv"]
    bag = tmp_path / "bags" / "trip"
    shutil.copytree(REPO_ROOT / "bag_replays" / "demo", bag)
    assert find_partitions(tmp_path / "bags") == [Partition(str(bag), "bag")]
    with pytest.raises(PartitionError, match="no partitions"):
        find_partitions(tmp_path / "bags", kinds=("parquet",))
    with pytest.raises(PartitionError, match="no such file"):
        find_partitions(tmp_path / "nowhere")


def test_the_vectorised_reader_equals_the_validator_and_falls_back_to_its_error(fleet, tmp_path):
    _, whole = fleet
    raw = whole.copy()
    raw["robot_action"] = raw["robot_action"].map({0: "unyield", 1: "yield"}, na_action="ignore")
    for frame in (whole, raw):
        pd.testing.assert_frame_equal(normalise_events(frame, "x"), validate_events(frame, "x"), check_exact=True)
    broken = whole.copy()
    broken.loc[5, "event"] = 9  # a gap in a participant's events
    write_partition(broken, tmp_path / "bad.parquet")
    with pytest.raises(EventLogError, match=r"bad\.parquet:7: participant .*event 9, expected 1"):
        read_partition(Partition(str(tmp_path / "bad.parquet"), "parquet"))
    broken = whole.copy()
    broken.loc[3, "trust"] = 8.0
    with pytest.raises(EventLogError, match=r"x:5: trust must be on 1\.\.7"):
        normalise_events(broken, "x")


# -- wbt fit ------------------------------------------------------------------------------------


def test_fleet_fit_on_dask_is_the_serial_pgmpy_fit_bit_for_bit(fleet, client, tmp_path, capsys):
    root, whole = fleet
    serial = fit_model(whole)  # what `wbt fit` does on the whole log
    on_dask, total = fit_fleet(find_partitions(root / "logs"), client=client)
    assert _same_cpds(on_dask, serial)
    assert total.events == len(whole) and len(total.participants) == whole["participant"].nunique()
    for prior in (["--prior", "bdeu", "--ess", "7"], ["--prior", "dirichlet", "--alpha", "0.5"]):
        serial_cmd = ["fit", "--out", str(tmp_path / "a.yaml"), "--force", "--data", str(root / "whole.csv")]
        dask_cmd = ["fit", "--out", str(tmp_path / "b.yaml"), "--force", "--data", str(root / "logs")]
        assert main([*serial_cmd, *prior]) == 0
        assert main([*dask_cmd, *prior, "--dask", client.scheduler.address]) == 0
        a, b = load_model(tmp_path / "a.yaml"), load_model(tmp_path / "b.yaml")
        assert _same_cpds(a, b)
        assert a.metadata["transitions"] == b.metadata["transitions"]
        assert b.metadata["data"]["participants"] == a.metadata["data"]["participants"]
    capsys.readouterr()


def test_a_trip_split_over_two_partitions_is_refused_with_one_line(fleet, tmp_path, capsys):
    root, whole = fleet
    pid = whole["participant"].iloc[0]
    trip = whole[whole["participant"] == pid]
    write_partition(trip.iloc[:2], tmp_path / "logs" / "a.parquet")
    write_partition(trip.iloc[2:].assign(event=trip["event"].iloc[2:] - 2), tmp_path / "logs" / "b.parquet")
    code = main(["fit", "--out", str(tmp_path / "m.yaml"), "--data", str(tmp_path / "logs"), "--dask", "serial"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "appears in 2 partitions" in err[0] and "a.parquet, " in err[0], err
    assert not (tmp_path / "m.yaml").exists()


def test_wbt_fit_dask_without_address_starts_a_machine_sized_local_cluster(fleet, tmp_path, capsys):
    root, whole = fleet
    assert main(["fit", "--out", str(tmp_path / "m.yaml"), "--data", str(root / "logs"), "--dask"]) == 0
    assert _same_cpds(load_model(tmp_path / "m.yaml"), fit_model(whole))
    capsys.readouterr()


# -- wbt filter ---------------------------------------------------------------------------------


def test_wbt_filter_on_dask_writes_the_serial_files_and_matches_one_whole_run(fleet, client, tmp_path, capsys):
    root, whole = fleet
    data = tmp_path / "in"
    shutil.copytree(root / "logs", data / "logs")
    shutil.copytree(REPO_ROOT / "bag_replays" / "demo", data / "bags" / "demo")
    opts = ["--data", str(data), "--objective", "tradeoff", "--yield-cost", "0.1", "--answers-as-reports", "--quiet"]
    assert main(["filter", "--out", str(tmp_path / "serial"), *opts]) == 0
    assert main(["filter", "--out", str(tmp_path / "dask"), *opts, "--dask", client.scheduler.address]) == 0
    manifest = pd.read_csv(tmp_path / "dask" / "manifest.csv")
    assert list(manifest["kind"]) == ["bag"] + ["parquet", "parquet", "csv"] * 2
    for name in manifest["file"]:
        assert (tmp_path / "dask" / name).read_bytes() == (tmp_path / "serial" / name).read_bytes(), name
    assert (tmp_path / "dask" / "manifest.csv").read_bytes() == (tmp_path / "serial" / "manifest.csv").read_bytes()
    parts = pd.concat([pd.read_parquet(tmp_path / "dask" / f) for f in manifest["file"][1:]], ignore_index=True)
    one = filter_log(whole, MODEL, "tradeoff", 0.1, answers_as_reports=True)
    parts = parts.sort_values(["participant", "event"], kind="mergesort").reset_index(drop=True)
    assert list(parts["participant"]) == list(one["participant"]) and list(parts["event"]) == list(one["event"])
    for col in ("mean_w", "mean_t", "mean_wo", "eu_unyield", "eu_yield"):  # docs: equal to 1e-12 (BLAS blocking)
        np.testing.assert_allclose(parts[col], one[col], rtol=1e-12, atol=1e-15)
    margin = (one["eu_yield"] - one["eu_unyield"]).abs().fillna(1.0) > 1e-9
    assert (parts["recommended"][margin] == one["recommended"][margin]).all()
    replay = pd.read_csv(tmp_path / "dask" / manifest["file"][0])
    assert len(replay) == manifest["rows"][0] and "recommendation" in replay.columns
    capsys.readouterr()


# -- wbt simulate -------------------------------------------------------------------------------


def test_wbt_simulate_on_dask_equals_the_serial_blocked_run(client, tmp_path, capsys):
    opts = ["simulate", "--trips", "900", "--block-trips", "300", "--events", "6", "--policies",
            "cim-tradeoff,always-yield,lookahead-h2", "--horizon", "2", "--objective", "tradeoff",
            "--yield-cost", "0.1", "--quiet", "--force"]  # fmt: skip
    assert main([*opts, "--json", str(tmp_path / "serial.json"), "--dask", "serial"]) == 0
    assert main([*opts, "--json", str(tmp_path / "dask.json"), "--dask", client.scheduler.address]) == 0
    serial, dask = (json.loads((tmp_path / f).read_text()) for f in ("serial.json", "dask.json"))
    assert serial == dask
    assert dask["policies"]["oracle"]["utility"]["n"] == 900
    capsys.readouterr()


def test_block_moments_equal_one_pass_over_the_same_trips_to_1e12():
    """The only float difference from one process is the reduction of the block moments."""
    cfg = SimulationConfig(trips=700, events=5, contributors=Contributors("random", p_scooter=0.6), seed=3)
    names = ["cim-wellbeing", "random"]
    got = simulate_fleet(MODEL, names, cfg, block_trips=200)
    blocks = [(b, min(200, 700 - lo), lo) for b, lo in enumerate(range(0, 700, 200))]
    per = [
        simulate_trips(MODEL, names + ["oracle"], replace(cfg, trips=n, seed=block_seed(3, b))) for b, n, _ in blocks
    ]
    for name in names:
        for metric in ("mean_w", "utility", "yield_rate"):
            values = np.concatenate([p[name][metric] for p in per])
            want, have = interval(values), got["policies"][name][metric]
            for key in ("mean", "ci_low", "ci_high"):
                assert math.isclose(have[key], want[key], rel_tol=1e-12, abs_tol=1e-15), (name, metric, key)
    first = simulate_block(SimulationBlock(0, 200, 0, MODEL, tuple(names + ["oracle"]), cfg))
    assert first[("policies", "random", "mean_w")][0] == 200


# -- wbt evaluate -------------------------------------------------------------------------------


def test_wbt_evaluate_on_dask_equals_the_serial_per_repeat_run(fleet, client, tmp_path, capsys):
    root, _ = fleet
    opts = ["evaluate", "--data", str(root / "whole.csv"), "--repeats", "3", "--folds", "3", "--no-baselines",
            "--selected", "none", "--quiet", "--force"]  # fmt: skip
    assert main([*opts, "--json", str(tmp_path / "serial.json"), "--dask", "serial"]) == 0
    assert main([*opts, "--json", str(tmp_path / "dask.json"), "--dask", client.scheduler.address]) == 0
    assert main([*opts, "--json", str(tmp_path / "plain.json")]) == 0
    serial, dask, plain = (json.loads((tmp_path / f).read_text()) for f in ("serial.json", "dask.json", "plain.json"))
    for res in (serial, dask, plain):
        res["meta"].pop("seconds"), res["meta"].pop("command")
    assert json.dumps(serial, sort_keys=True) == json.dumps(dask, sort_keys=True)  # NaN-safe equality

    def keys(d, prefix=()):
        return {
            k for key, v in d.items() for k in (keys(v, prefix + (key,)) if isinstance(v, dict) else {prefix + (key,)})
        }

    assert keys(dask) - keys(plain) == {("meta", "repeat_seeds")} and not keys(plain) - keys(dask)
    assert dask["meta"]["repeats"] == 3
    capsys.readouterr()


def test_blocks_take_the_contributor_sequences_of_their_place_in_the_serial_run():
    """Trip n of a run uses fixed sequence n % m; block b's trip j is trip b * block_trips + j."""
    from wbt_ros.engine import batch

    kinds = np.array([[batch.ROBOT, batch.ROBOT], [batch.ROBOT, batch.SCOOTER]])  # A: no decision, B: one
    con = Contributors("fixed", kinds=kinds, robot_actions=np.full(kinds.shape, -1))
    cfg = SimulationConfig(trips=6, events=2, contributors=con, seed=1)
    got = simulate_fleet(MODEL, ["always-yield"], cfg, block_trips=3)  # blocks A,B,A and B,A,B
    assert got["policies"]["always-yield"]["yield_rate"]["n"] == 3  # trips with a decision, as serially
    assert got["policies"]["always-yield"]["yield_rate"]["mean"] == 1.0


def test_a_failed_filter_run_changes_nothing(fleet, tmp_path, capsys):
    root, whole = fleet
    shutil.copytree(root / "logs", tmp_path / "logs")
    broken = whole[whole["participant"].str.startswith("s1d1-")].copy()
    broken.loc[broken.index[4], "wellbeing"] = 9.0
    write_partition(broken, tmp_path / "logs" / "scooter=s1" / "day=1.parquet")
    code = main(["filter", "--data", str(tmp_path / "logs"), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "day=1.parquet:6: wellbeing must be on 1..7" in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["logs"]  # no OUT, no partial folder
