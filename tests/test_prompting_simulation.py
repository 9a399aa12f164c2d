"""Prompting the simulated rider (issue 32 item 3): answer models draw at their rates, ``never`` is
the plain simulation, ``always`` asks at every decision, and the Monte-Carlo value equals the exact one."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wbt_ros.engine import CompiledModel, batch
from wbt_ros.engine.lookahead import Planning
from wbt_ros.engine.query_value import QueryValue
from wbt_ros.engine.report_likelihood import ReportLikelihood
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL, SELECTED_MODEL
from wbt_ros.simulation import SimulationConfig, simulate_trips
from wbt_ros.simulation.prompting import AnswerModel, Prompter, Prompting, choose
from wbt_ros.simulation.prompting_exact import exact_prompting_value
from wbt_ros.simulation.run import METRICS

EXTRA = METRICS + ("decision_utility", "prompts")


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def _ask(model, prompting, n, node_sd=0.5, seed=0):
    cm = CompiledModel.from_model(model)
    rng = np.random.default_rng(seed)
    wt, wo = batch.prior(cm, n)
    intention = (rng.random(n) < 0.5).astype(np.int64)
    w, t = np.full(n, 2), np.full(n, 4)
    prompter = Prompter(cm, prompting, "wellbeing", 0.0, Planning(), node_sd)
    ctx = np.zeros(n, dtype=np.int64)
    b, stated, asked = prompter.ask(wt, wo, np.full(n, -1), intention, w, t, ctx, rng.random((4, n)))
    return b, stated, asked, intention


def test_intention_answers_come_with_p_answer_and_are_flipped_with_flip(model):
    n = 40_000
    b, stated, asked, intention = _ask(model, Prompting("always", answers=AnswerModel(0.7, 0.2)), n)
    assert asked.sum() == n
    answered = stated >= 0
    assert abs(answered.mean() - 0.7) < 5 * np.sqrt(0.7 * 0.3 / n)
    flipped = (stated[answered] != intention[answered]).mean()
    assert abs(flipped - 0.2) < 5 * np.sqrt(0.2 * 0.8 / answered.sum())
    # the node conditioned on what was said, not on the truth
    cm = CompiledModel.from_model(model)
    said_yield = np.flatnonzero(stated == 1)[:5]
    want = batch.condition_on_intention(cm, batch.prior(cm, 5)[0], np.ones(5, dtype=np.int64))
    np.testing.assert_allclose(b[said_yield], want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(b[~answered], batch.prior(cm, int((~answered).sum()))[0])


def test_self_reports_are_drawn_through_the_riders_report_likelihood(model):
    """Node sd 0: its belief collapses on the reported bins, which follow the rider's sd-1 likelihood."""
    n = 30_000
    prompting = Prompting("always", kinds=("wellbeing_trust",), answers=AnswerModel(1.0, 0.0, 1.0))
    b, stated, asked, _ = _ask(model, prompting, n, node_sd=0.0)
    assert asked.sum() == n and (stated == -1).all()
    joint = b.reshape(n, 6, 6)
    w_rep, t_rep = joint.sum(axis=2).argmax(axis=1), joint.sum(axis=1).argmax(axis=1)
    assert np.allclose(joint.sum(axis=2).max(axis=1), 1.0)  # hard evidence: one bin
    m = ReportLikelihood(1.0).matrix()
    for got, true_bin in ((w_rep, 2), (t_rep, 4)):
        freq = np.bincount(got, minlength=6) / n
        assert (np.abs(freq - m[:, true_bin]) < 5 * np.sqrt(m[:, true_bin] * (1 - m[:, true_bin]) / n) + 1e-9).all()


def test_the_voi_policy_asks_the_most_valuable_question_above_its_cost():
    values = QueryValue(0.5, {"intention": 0.01, "wellbeing": 0.03})
    assert choose(Prompting("voi", ("intention", "wellbeing"), 0.005), values) == "wellbeing"
    assert choose(Prompting("voi", ("intention", "wellbeing"), 0.02), values) == "wellbeing"
    assert choose(Prompting("voi", ("intention", "wellbeing"), 0.03), values) is None  # strictly above
    zero = QueryValue(0.5, {"wellbeing": 0.0, "intention": 0.0})
    assert choose(Prompting("always", ("wellbeing", "intention")), zero) == "intention"  # QUERY_KINDS order
    assert choose(Prompting("never", ("intention",)), values) is None
    with pytest.raises(ValueError, match="prompt kinds"):
        Prompting("voi", ("mood",))
    with pytest.raises(ValueError, match="p_answer"):
        AnswerModel(1.5)


def test_never_is_the_plain_simulation_draw_for_draw(model):
    cfg = SimulationConfig(trips=3000, events=6, intentions_stated=False, report_probability=0.3, seed=4)
    plain = simulate_trips(model, ["cim-wellbeing"], cfg, metrics=EXTRA)["cim-wellbeing"]
    never = simulate_trips(model, ["cim-wellbeing"], replace(cfg, prompting=Prompting("never")), metrics=EXTRA)
    for m in EXTRA:
        np.testing.assert_array_equal(never["cim-wellbeing"][m], plain[m])
    assert (plain["prompts"] == 0).all()


def test_always_asking_a_truthful_rider_is_the_simulation_with_stated_intentions(model):
    """Asked before every decision, always answering, never flipping: the node knows what it knows
    when the rider states it -- the same trips, draw for draw."""
    hidden = SimulationConfig(trips=3000, events=6, intentions_stated=False, seed=5)
    asked = simulate_trips(model, ["cim-trust"], replace(hidden, prompting=Prompting("always")), metrics=EXTRA)
    stated = simulate_trips(model, ["cim-trust"], replace(hidden, intentions_stated=True), metrics=EXTRA)
    np.testing.assert_array_equal(asked["cim-trust"]["prompts"], np.full(3000, 3.0))  # every decision
    for m in METRICS:
        np.testing.assert_array_equal(asked["cim-trust"][m], stated["cim-trust"][m])


@pytest.mark.parametrize(
    "which,prompting,objective",
    [
        ("paper", Prompting("always", answers=AnswerModel(0.7, 0.15)), "wellbeing"),
        ("paper", Prompting("voi", ("intention", "wellbeing"), 0.03, AnswerModel(0.8, 0.1, 1.0)), "trust"),
        ("selected", Prompting("voi", ("intention", "wellbeing_trust"), 0.008, AnswerModel(0.9, 0.0)), "tradeoff"),
    ],
)
def test_monte_carlo_equals_the_exact_value_of_every_history(which, prompting, objective):
    model = load_model(DEFAULT_MODEL if which == "paper" else SELECTED_MODEL)
    cfg = SimulationConfig(
        trips=20_000,
        events=4,
        intentions_stated=False,
        objective=objective,
        yield_cost=0.1,
        seed=6,
        prompting=prompting,
    )
    got = simulate_trips(model, [f"cim-{objective}"], cfg, metrics=EXTRA)[f"cim-{objective}"]
    want = exact_prompting_value(model, prompting, objective, 0.1, 4)
    for key in ("decision_utility", "prompts"):
        x = got[key]
        assert abs(x.mean() - want[key]) < 4.5 * x.std() / np.sqrt(len(x)) + 1e-9, (key, x.mean(), want[key])
    if prompting.policy == "voi":
        assert 0 < want["prompts"] < 2, "the cost should cut some questions and not all"


def test_cli_prompt_sweep_prints_the_curve_with_exact_values_and_plots_it(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="matplotlib (optional group 'fit') is not installed")
    from wbt_ros.cli import main

    png = tmp_path / "pareto.png"
    args = ["simulate", "--quiet", "--trips", "2000", "--events", "4", "--intentions", "hidden"]
    args += ["--prompt-sweep", str(png), "--prompt-costs", "0,0.02,0.05", "--answer-probability", "0.9"]
    assert main(args) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.startswith(("never", "always", "voi"))]
    assert [ln.split()[0] for ln in lines] == ["never", "always", "voi", "voi", "voi"]
    assert "prompts," in lines[0] and "no exact values" not in out  # 4 events: enumerated
    rows = png.with_suffix(".csv").read_text().splitlines()
    assert rows[0].startswith("policy,cost,prompts_per_trip") and len(rows) == 6
    assert main(args) == 2  # exists: refused
    assert "exists; pass --force" in capsys.readouterr().err


def test_cli_simulate_with_prompting_names_it_in_the_header(capsys):
    from wbt_ros.cli import main

    args = ["simulate", "--quiet", "--trips", "200", "--events", "4", "--policies", "cim-wellbeing", "--prompt", "voi"]
    assert main(args + ["--prompt-cost", "0.01", "--answer-flip", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "prompting: voi (intention), cost 0.01; rider answers with P = 1, intention flipped with P = 0.1" in out
    assert out.count("prompts/trip") == 2  # the CIM and the oracle


@pytest.mark.parametrize(
    "args,match",
    [
        (["--prompt", "voi", "--prompt-kinds", "mood"], "prompt kinds"),
        (["--prompt", "voi", "--answer-probability", "1.2"], "p_answer"),
        (["--prompt", "voi", "--prompt-cost", "-1"], "prompt cost"),
        (["--prompt-sweep", "x.svg"], "--prompt-sweep must name a .png"),
        (["--prompt-sweep", "x.png", "--prompt-costs", "0:1:0"], "--prompt-costs"),
        (["--riders", "5", "--prompt", "always"], "--riders does not prompt"),
    ],
)
def test_cli_prompting_bad_arguments_give_one_line(args, match, capsys, tmp_path, monkeypatch):
    from wbt_ros.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1


def test_the_sweep_rows_pair_with_never_and_carry_exact_values_only_when_enumerable(model):
    from wbt_ros.simulation.prompting_sweep import pareto_front, prompting_sweep

    short = SimulationConfig(trips=1000, events=4, intentions_stated=False, seed=7)
    rows = prompting_sweep(model, [0.0, 1.0], short, answers=AnswerModel(0.9, 0.0))
    assert [r["policy"] for r in rows] == ["never", "always", "voi", "voi"]
    never, always, cheap, dear = rows
    assert never["gain_vs_never"] == 0.0 and never["prompts_per_trip"] == 0.0
    assert always["prompts_per_trip"] == 2.0 and always["exact_prompts_per_trip"] == pytest.approx(2.0)
    assert dear["prompts_per_trip"] == 0.0 and dear["gain_vs_never"] == 0.0  # no VOI reaches 1
    assert all(not np.isnan(r["exact_utility_per_decision"]) for r in rows)
    long = prompting_sweep(model, [0.02], replace(short, events=10, trips=200))
    assert all(np.isnan(r["exact_utility_per_decision"]) for r in long)
    pts = [
        {"prompts_per_trip": 0.0, "utility_per_decision": 0.5},
        {"prompts_per_trip": 1.0, "utility_per_decision": 0.6},
        {"prompts_per_trip": 1.5, "utility_per_decision": 0.55},  # dominated: more prompts, less utility
        {"prompts_per_trip": 2.0, "utility_per_decision": 0.7},
    ]
    assert [p["prompts_per_trip"] for p in pareto_front(pts)] == [0.0, 1.0, 2.0]
