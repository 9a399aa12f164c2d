"""Figures 5 and 6: written as PNG + CSV, the CSV holds exactly the engine's numbers, no silent overwrite."""

from __future__ import annotations

import csv

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="matplotlib (optional group 'fit') is not installed")

from wbt_ros.cli import main
from wbt_ros.engine import CompiledModel, policy_cost_sweep, prior, scooter_curve
from wbt_ros.fitting.report.figures import DEFAULT_COSTS, plot_inference, plot_policy, policy_facts
from wbt_ros.model import random_model, save_model
from wbt_ros.model.definition import ACTION_STATES

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def model():
    return random_model(np.random.default_rng(42))


@pytest.fixture
def model_file(tmp_path, model):
    return save_model(model, tmp_path / "model.yaml")


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_inference_figure_csv_holds_the_engines_scooter_curves(tmp_path, model):
    png, csv_path = plot_inference(model, tmp_path / "fig5.png", n_events=7)
    assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 10_000
    rows = read_csv(csv_path)
    assert len(rows) == 4 * 8
    cm = CompiledModel.from_model(model)
    for action in (0, 1):
        for aligned in (True, False):
            curve = scooter_curve(cm, action, aligned, 7)
            sel = [r for r in rows if r["action"] == ACTION_STATES[action] and r["aligned"] == str(int(aligned))]
            assert [int(r["event"]) for r in sel] == list(range(8))
            for key in ("w", "t", "wO"):
                np.testing.assert_allclose([float(r[key]) for r in sel], curve[key], rtol=0, atol=1e-15)


def test_policy_figure_csv_holds_the_engines_cost_sweep(tmp_path, model):
    png, csv_path = plot_policy(model, tmp_path / "fig6.png")
    assert png.read_bytes()[:8] == PNG_MAGIC
    rows = read_csv(csv_path)
    cm = CompiledModel.from_model(model)
    sweep = policy_cost_sweep(cm, prior(cm), DEFAULT_COSTS)
    none = [r for r in rows if r["evidence"] == "none"]
    assert [r["action"] for r in none] == [ACTION_STATES[a] for a in sweep["none"]]
    for b in range(6):
        sel = [r for r in rows if r["evidence"] == "w[k-1]" and r["w_prev"] == f"{0.2 * b:.1f}"]
        assert [r["action"] for r in sel] == [ACTION_STATES[a] for a in sweep["by_w_bin"][:, b]]


def test_policy_facts_switch_costs_are_where_the_sweep_changes(model):
    facts = policy_facts(model)
    cm = CompiledModel.from_model(model)
    none = policy_cost_sweep(cm, prior(cm), DEFAULT_COSTS)["none"]
    for c in facts["tradeoff"]["no_evidence_switch_costs"]:
        n = int(np.flatnonzero(np.isclose(DEFAULT_COSTS, c))[0])
        assert none[n] != none[n - 1]
    assert set(facts["no_evidence"]) == {"wellbeing", "trust"}


def test_figures_refuse_to_overwrite_png_or_csv_unless_forced(tmp_path, model):
    out = tmp_path / "f.png"
    (tmp_path / "f.csv").write_text("keep me")
    with pytest.raises(FileExistsError, match="f.csv: exists"):
        plot_inference(model, out)
    assert (tmp_path / "f.csv").read_text() == "keep me" and not out.exists()
    plot_inference(model, out, force=True)
    assert (tmp_path / "f.csv").read_text().startswith("action,aligned,event")


def test_wbt_plot_cli_writes_both_figures_and_reports_bad_paths_in_one_line(tmp_path, model_file, capsys):
    for figure in ("inference", "policy"):
        out = tmp_path / f"{figure}.png"
        assert main(["plot", figure, "--model", str(model_file), "--out", str(out)]) == 0
        assert out.exists() and out.with_suffix(".csv").exists()
        assert main(["plot", figure, "--model", str(model_file), "--out", str(out)]) == 2
        assert "exists; pass --force" in capsys.readouterr().err
    assert main(["plot", "policy", "--model", str(model_file), "--out", str(tmp_path / "x.jpg")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "must be a .png" in err[0]
    assert main(["plot", "policy", "--model", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "y.png")]) == 2
    assert "model file not found" in capsys.readouterr().err
