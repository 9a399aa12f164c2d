"""``wbt replay BAG --plot F.png``: the PNG and, beside it, the CSV of exactly the replay's numbers
(same machine: compared exactly with a replay in this process), the event marks per message, no
silent overwrite, and the bound on the number of messages."""

from __future__ import annotations

import csv
import dataclasses

import pytest

pytest.importorskip("matplotlib", reason="matplotlib (optional group 'fit') is not installed")
pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")

from wbt_ros.bags import trip_figure
from wbt_ros.bags.replay import replay_offline
from wbt_ros.bags.trip_figure import MAX_MESSAGES, plot_trip, trip_rows
from wbt_ros.cli import main
from wbt_ros.model import load_model
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("name", ["trip_mixed", "rejected_inputs", "typed_late_intention"])
def test_the_trip_csv_holds_the_replays_numbers_and_one_mark_per_message(name, model, tmp_path):
    result = replay_offline(BAG_DIR / name, model)
    png, csv_path = plot_trip(result, tmp_path / "trip.png")
    assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 20_000
    rows = read_csv(csv_path)
    assert len(rows) == len(result.rows)
    for got, row in zip(rows, result.rows):
        for key in ("mean_w", "sd_w", "mean_t", "sd_t", "mean_wO", "sd_wO", "eu_unyield", "eu_yield"):
            assert float(got[key]) == getattr(row, key)  # repr round-trips float64 exactly
        assert float(got["eu_gap"]) == row.eu_yield - row.eu_unyield
        assert got["status"] == row.status
        shown = row.index == 0 or row.recommendation_due
        assert got["recommendation"] == (row.recommendation if shown else "")
    assert {r["lane"] for r in rows[1:]} <= set(trip_figure.LANES)
    assert all(r["mark"] for r in rows[1:])


def test_typed_events_are_marked_with_their_action_and_std_ones_with_their_value(model):
    typed = trip_rows(replay_offline(BAG_DIR / "typed_late_intention", model))
    assert [(r["lane"], r["mark"]) for r in typed[3:6]] == [
        ("contributor", "scooter"),
        ("scooter action", "yield"),
        ("intention", "unyield"),
    ]
    assert typed[9]["lane"] == "report" and typed[9]["mark"] == "w5 t6"
    rejected = trip_rows(replay_offline(BAG_DIR / "rejected_inputs", model))
    assert any(r["mark"] == "invalid" and r["status"] == "rejected" for r in rejected)


def test_plot_refuses_to_overwrite_unless_forced_and_bounds_the_messages(model, tmp_path):
    result = replay_offline(BAG_DIR / "demo", model)
    plot_trip(result, tmp_path / "d.png")
    with pytest.raises(FileExistsError):
        plot_trip(result, tmp_path / "d.png")
    plot_trip(result, tmp_path / "d.png", force=True)
    with pytest.raises(ValueError, match=r"\.png"):
        plot_trip(result, tmp_path / "d.jpg")
    long = dataclasses.replace(result, rows=result.rows * (MAX_MESSAGES // len(result.rows) + 1))
    with pytest.raises(ValueError, match=f"at most {MAX_MESSAGES}"):
        plot_trip(long, tmp_path / "long.png")
    assert not (tmp_path / "long.png").exists()


def test_wbt_replay_plot_writes_png_and_csv_and_refuses_existing_files_in_one_line(tmp_path, capsys):
    out = tmp_path / "trip.png"
    assert main(["replay", str(BAG_DIR / "trip_mixed"), "--quiet", "--plot", str(out)]) == 0
    assert out.exists() and out.with_suffix(".csv").exists()
    capsys.readouterr()
    assert main(["replay", str(BAG_DIR / "trip_mixed"), "--quiet", "--plot", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists" in err[0]
    same = str(out.with_suffix(".csv"))
    assert main(["replay", str(BAG_DIR / "trip_mixed"), "--plot", str(out), "--out", same, "--force"]) == 2
    assert "is the CSV that --plot" in capsys.readouterr().err
    assert main(["replay", str(BAG_DIR / "trip_mixed"), "--plot", str(tmp_path / "x.svg")]) == 2


def test_the_figure_is_over_time_names_each_events_other_road_user_and_each_rejections_reason(model, tmp_path):
    """Issue 31: the x axis was the message index, the other road user absent, rejections "invalid"."""
    import subprocess
    import sys

    out = tmp_path / "multi.png"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "wbt_ros.cli",
            "replay",
            str(BAG_DIR / "typed_multi_agent"),
            "--quiet",
            "--plot",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    rows = read_csv(out.with_suffix(".csv"))
    result = replay_offline(BAG_DIR / "typed_multi_agent", model)
    assert [float(r["time_s"]) for r in rows] == [row.time_s for row in result.rows]
    others = {r["other_road_user"] for r in rows[1:]}
    assert len(others - {""}) >= 2, others  # the bag's road users, each named
    xs, width = trip_figure.time_axis(trip_rows(result))
    assert xs[1:] == [row.time_s for row in result.rows[1:]] and xs[0] < 0 < width
    rejected = [r for r in read_csv_of(BAG_DIR / "rejected_inputs", model, tmp_path) if r["status"] == "rejected"]
    assert rejected and all(r["reason"] and r["reason"] != "invalid" for r in rejected)
    lines = trip_figure.rejection_lines(trip_rows(replay_offline(BAG_DIR / "rejected_inputs", model)))
    assert len(lines) == len(rejected) == 8 and lines[0].startswith("#1 at 1 s, interaction/scooter_action: rejected, ")


def read_csv_of(bag, model, tmp_path):
    _, csv_path = plot_trip(replay_offline(bag, model), tmp_path / f"{bag.name}.png")
    return read_csv(csv_path)
