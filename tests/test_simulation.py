"""Policy simulation: the generative rider is the model, the filter agrees with it, runs are paired."""

import json
from dataclasses import replace

import numpy as np
import pytest

from wbt_ros.cli import main
from wbt_ros.engine import CompiledModel
from wbt_ros.model import load_model
from wbt_ros.model.model_file import random_model
from wbt_ros.paths import DEFAULT_MODEL, DEMO_BAG
from wbt_ros.simulation import Contributors, GenerativeRider, SimulationConfig, cost_sweep, simulate, simulate_trips
from wbt_ros.simulation.rider import report_values


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL)


def test_generative_rider_draws_from_the_model_cpds():
    rng = np.random.default_rng(0)
    model = random_model(rng)
    rider = GenerativeRider.from_model(model)
    n = 200_000
    w, t, wo = rider.initial(rng.random((3, n)))
    cm = CompiledModel.from_model(model)
    joint = np.bincount(w * 6 + t, minlength=36) / n
    se = np.sqrt(cm.prior_wt * (1 - cm.prior_wt) / n)
    assert (np.abs(joint - cm.prior_wt) < 5 * se + 1e-9).all()
    # one scooter step from a fixed state: yield with intention yield (aligned)
    w0, t0 = np.full(n, 2), np.full(n, 4)
    w1, t1, _ = rider.scooter(
        w0, t0, np.zeros(n, dtype=int), np.ones(n, dtype=int), np.ones(n, dtype=int), rng.random((3, n))
    )
    want = cm.r_joint[1, 1][2 * 6 + 4]  # P(w', t' | w=2, t=4, yield, aligned)
    got = np.bincount(w1 * 6 + t1, minlength=36) / n
    assert (np.abs(got - want) < 5 * np.sqrt(want * (1 - want) / n) + 1e-9).all()


def _wide_random_model(seed):
    """A random model whose four rider transitions are stored in the wide layout
    (``definition.WIDE_SPECS``): what ``wbt select`` writes when it picks e.g. ``logit_pooled``."""
    from wbt_ros.model.definition import WIDE_SPECS

    rng = np.random.default_rng(seed)
    model = random_model(rng)
    for (section, variable), spec in WIDE_SPECS.items():
        cols = rng.dirichlet(np.ones(spec.card), size=int(np.prod(spec.tensor_shape[1:])))
        model.cpds[section][variable] = cols.T.reshape(spec.tensor_shape)
    return model


def test_generative_rider_reads_the_wide_layout_the_selection_can_write():
    """Every parent of a wide CPD moves the simulated rider's step exactly as it moves the filter's
    kernel (a rider that ignored t[k-1] or aR would match only the engine's layout)."""
    model = _wide_random_model(7)
    assert model.spec("r_dbn", "w[k]").parents == ("w[k-1]", "al[k]", "t[k]", "t[k-1]", "aR[k]")
    rider, cm = GenerativeRider.from_model(model), CompiledModel.from_model(model)
    rng = np.random.default_rng(8)
    n = 200_000
    for w, t, action, intention in ((2, 4, 1, 1), (2, 1, 0, 1), (5, 0, 1, 0)):
        w0, t0 = np.full(n, w), np.full(n, t)
        w1, t1, _ = rider.scooter(
            w0, t0, np.zeros(n, dtype=int), np.full(n, action), np.full(n, intention), rng.random((3, n))
        )
        want = cm.r_joint[action, int(action == intention)][w * 6 + t]
        got = np.bincount(w1 * 6 + t1, minlength=36) / n
        assert (np.abs(got - want) < 5 * np.sqrt(want * (1 - want) / n) + 1e-9).all(), (w, t, action)
        w1, t1, _ = rider.robot(w0, t0, np.zeros(n, dtype=int), np.full(n, action), rng.random((3, n)))
        want = cm.o_joint[action][w * 6 + t]
        got = np.bincount(w1 * 6 + t1, minlength=36) / n
        assert (np.abs(got - want) < 5 * np.sqrt(want * (1 - want) / n) + 1e-9).all(), (w, t, action)
    # the wide steps really depend on the added parents (else the check above proves little)
    assert np.abs(cm.r_joint[1, 1][2 * 6 + 4] - cm.r_joint[1, 1][2 * 6 + 1]).max() > 0.05


def test_self_reports_are_drawn_from_the_report_likelihood():
    from wbt_ros.engine import ReportLikelihood
    from wbt_ros.model import likert_to_bin

    m = ReportLikelihood(0.8).matrix()
    rng = np.random.default_rng(1)
    vals = report_values(np.full(100_000, 3), m, rng.random(100_000))
    got = np.bincount([likert_to_bin(v) for v in vals[:20000]], minlength=6) / 20000
    assert np.abs(got - m[:, 3]).max() < 0.015


def test_the_filter_is_calibrated_on_its_own_riders(model):
    """Well-specified: the node's mean belief over trips equals the mean true state."""
    from wbt_ros.engine import batch
    from wbt_ros.simulation import run as R

    cfg = SimulationConfig(trips=60_000, events=6, contributors=Contributors("random", p_scooter=0.5), seed=3)
    cm, rider = CompiledModel.from_model(model), GenerativeRider.from_model(model)
    seen = {}

    def spy(ctx):
        seen.setdefault("belief_w", []).append(ctx.wt @ batch.W_OF_STATE)
        seen.setdefault("true_w", []).append(np.asarray(ctx.true_w, dtype=float) / 5)
        return (ctx.u < 0.5).astype(np.int64)

    R._chunk(cm, rider, spy, cfg, 0, cfg.trips, 0, np.eye(6))
    b, tw = np.concatenate(seen["belief_w"]), np.concatenate(seen["true_w"])
    assert abs(b.mean() - tw.mean()) < 4 * tw.std() / np.sqrt(len(tw))


def test_runs_are_seeded_and_paired(model):
    cfg = SimulationConfig(trips=3000, events=8, seed=5)
    a = simulate_trips(model, ["cim-wellbeing", "random"], cfg)
    b = simulate_trips(model, ["random", "cim-wellbeing"], cfg)
    for name in ("cim-wellbeing", "random"):
        for m in a[name]:
            np.testing.assert_array_equal(a[name][m], b[name][m])
    c = simulate_trips(model, ["random"], replace(cfg, seed=6))
    assert not np.array_equal(a["random"]["mean_w"], c["random"]["mean_w"])


def test_look_ahead_with_horizon_one_is_the_cim_trip_for_trip(model):
    cfg = SimulationConfig(trips=2000, events=8, objective="tradeoff", yield_cost=0.12, horizon=1)
    got = simulate_trips(model, ["lookahead-h1", "cim-tradeoff"], cfg)
    for m in got["cim-tradeoff"]:
        np.testing.assert_array_equal(got["lookahead-h1"][m], got["cim-tradeoff"][m])


def test_summaries_and_oracle(model):
    cfg = SimulationConfig(trips=4000, events=10, objective="wellbeing", seed=1)
    res = simulate(model, ["always-yield", "always-unyield", "random", "follow-intention"], cfg)
    p = res["policies"]
    assert p["always-yield"]["yield_rate"]["mean"] == 1.0 and p["always-unyield"]["yield_rate"]["mean"] == 0.0
    assert 0.45 < p["random"]["yield_rate"]["mean"] < 0.55
    assert p["oracle"]["gap_to_oracle"]["mean"] == 0.0
    assert p["random"]["gap_to_oracle"]["ci_low"] > 0  # a coin is clearly worse than knowing the state
    for s in p.values():
        assert s["mean_w"]["ci_low"] <= s["mean_w"]["mean"] <= s["mean_w"]["ci_high"]


def test_cost_sweep_yields_less_as_yielding_costs_more(model):
    rows = cost_sweep(model, [0.0, 0.5, 2.0], SimulationConfig(trips=2000, events=6))
    cim = {r["yield_cost"]: r for r in rows if r["policy"] == "cim-tradeoff"}
    assert cim[0.0]["yield_rate"] >= cim[0.5]["yield_rate"] >= cim[2.0]["yield_rate"] == 0.0
    assert {r["policy"] for r in rows} == {"cim-tradeoff", "always-yield", "always-unyield", "follow-intention"}


def test_contributors_from_a_bag_and_from_a_log(tmp_path, model):
    pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
    pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
    from wbt_ros.simulation.sources import contributors_from_bag, contributors_from_log

    con = contributors_from_bag(DEMO_BAG)
    assert con.mode == "fixed" and con.kinds.shape[0] == 1 and (con.kinds > 0).sum() > 2
    log = tmp_path / "events.csv"
    log.write_text(
        "participant,event,contributor,robot_action,scooter_action,intention,wellbeing,trust\n"
        "a,0,robot,yield,,,4,4\na,1,scooter,,unyield,yield,3,3\nb,0,scooter,,yield,,5,5\n"
    )
    from wbt_ros.fitting.data.study_data import load_events

    con = contributors_from_log(load_events(log), str(log))
    assert con.kinds.tolist() == [[1, 2], [2, 0]] and con.robot_actions[0, 0] == 1
    res = simulate(model, ["always-yield"], SimulationConfig(trips=10, contributors=con))
    assert res["config"]["events"] == 2


def test_cli_simulate_writes_results_and_sweep(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="matplotlib (optional group 'fit') is not installed")
    out, png = tmp_path / "sim.json", tmp_path / "sweep.png"
    rc = main(
        [
            "simulate",
            "--trips",
            "500",
            "--events",
            "6",
            "--quiet",
            "--objective",
            "tradeoff",
            "--yield-cost",
            "0.1",
            "--horizon",
            "2",
            "--json",
            str(out),
            "--sweep",
            str(png),
            "--sweep-costs",
            "0:0.3:0.15",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "lookahead-h2 - cim-tradeoff" in text and "gap to oracle" in text
    res = json.loads(out.read_text())
    assert set(res["policies"]) >= {
        "cim-wellbeing",
        "cim-trust",
        "cim-tradeoff",
        "always-yield",
        "always-unyield",
        "follow-intention",
        "random",
        "lookahead-h2",
        "oracle",
    }
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.with_suffix(".csv").read_text().startswith("yield_cost")
    assert main(["simulate", "--trips", "10", "--quiet", "--json", str(out)]) == 2  # exists: refused
    assert "exists" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args,match",
    [
        (["--trips", "1"], "--trips"),
        (["--horizon", "0"], "--horizon"),
        (["--p-scooter", "2"], "--p-scooter"),
        (["--contributors", "tram"], "--contributors"),
        (["--policies", "cim-happiness"], "unknown policy"),
        (["--sweep", "x.png", "--sweep-costs", "1:0:0.1"], "--sweep-costs"),
        (["--contributors", "log:/nonexistent/x.csv"], "not found"),
    ],
)
def test_cli_simulate_bad_arguments_give_one_line(args, match, capsys, tmp_path, monkeypatch):
    if args[0] == "--contributors" and args[1].startswith("log:"):
        pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1


def _exact_trip_means(model, objective, plan, n_events, p_robot_yield):
    """Exact E[mean w over the trip], E[w at the end] and E[yield rate] by enumerating every observable
    history (robot actions, stated intentions) with the tracker: alternating contributors, robot first.

    The simulated rider is the model and the policy a function of what the node saw, so the node's
    belief after a history is the exact posterior and its mean the rider's expected state."""
    from wbt_ros.engine import BeliefTracker
    from wbt_ros.engine.events import Contributor, RiderIntention, RobotAction, ScooterAction

    tracker = BeliefTracker(model, objective, 0.0, planning=plan)
    totals = {"mean_w": 0.0, "end_w": 0.0, "yields": 0.0}

    def walk(k, p):
        if k == n_events:
            totals["end_w"] += p * tracker.summary().mean_w
            return
        saved = tracker.snapshot()
        if k % 2 == 0:
            for a, q in ((0, 1 - p_robot_yield), (1, p_robot_yield)):
                tracker.restore(saved)
                tracker.apply(Contributor("robot"))
                tracker.apply(RobotAction(a))
                totals["mean_w"] += p * q * tracker.summary().mean_w / n_events
                walk(k + 1, p * q)
        else:
            tracker.apply(Contributor("scooter"))
            p_yes = tracker.summary().p_intention_yield
            opened = tracker.snapshot()
            for i, q in ((0, 1 - p_yes), (1, p_yes)):
                tracker.restore(opened)
                tracker.apply(RiderIntention(i))
                action = tracker.recommend().action
                tracker.apply(ScooterAction(action))
                totals["yields"] += p * q * action / (n_events // 2)
                totals["mean_w"] += p * q * tracker.summary().mean_w / n_events
                walk(k + 1, p * q)
        tracker.restore(saved)

    walk(0, 1.0)
    return totals


def _ip_random_model(seed):
    model = random_model(np.random.default_rng(seed), concentration=0.6)
    p_yield = np.array([[0.5, 0.1, 0.9]] * 6) + np.linspace(-0.05, 0.05, 6)[:, None]
    model.cpds["r_dbn"]["i[k]"] = np.stack([1 - p_yield, p_yield])
    return model


@pytest.mark.parametrize(
    "which,policy,objective",
    [
        ("selected", "lookahead-h3", "wellbeing"),
        ("selected", "cim-wellbeing", "wellbeing"),
        ("ip-random", "lookahead-h2", "trust"),
        ("paper", "lookahead-h3", "wellbeing"),
    ],
)
def test_simulation_equals_exact_enumeration_of_every_history(which, policy, objective):
    """Rider, filter, ip state and policy together: 60k simulated trips against the exact expectation."""
    from wbt_ros.engine.lookahead import Planning
    from wbt_ros.paths import SELECTED_MODEL

    model = {"selected": lambda: load_model(SELECTED_MODEL), "paper": lambda: load_model(DEFAULT_MODEL)}.get(
        which, lambda: _ip_random_model(4)
    )()
    cfg = SimulationConfig(trips=60_000, events=6, p_robot_yield=0.3, objective=objective, horizon=3, seed=2)
    h = int(policy.rsplit("h", 1)[1]) if policy.startswith("lookahead") else 1
    plan = Planning(h, 0.5, 0.3, ("robot", "scooter"), "stated")
    want = _exact_trip_means(model, objective, plan, cfg.events, cfg.p_robot_yield)
    got = simulate_trips(model, [policy], cfg)[policy]
    for metric, key in (("mean_w", "mean_w"), ("end_w", "end_w"), ("yield_rate", "yields")):
        x = got[metric]
        assert abs(x.mean() - want[key]) < 4.5 * x.std() / np.sqrt(len(x)) + 1e-12, (metric, x.mean(), want[key])


def test_the_simulated_rider_draws_its_intention_given_the_previous_stated_one():
    rider = GenerativeRider.from_model(_ip_random_model(5))
    rng = np.random.default_rng(0)
    n = 100_000
    w = np.full(n, 3)
    for ctx, p in ((0, 0.5), (1, 0.1), (2, 0.9)):
        got = rider.intention(w, rng.random(n), np.full(n, ctx)).mean()
        assert abs(got - (p + np.linspace(-0.05, 0.05, 6)[3])) < 0.01
