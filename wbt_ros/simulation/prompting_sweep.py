"""What prompting buys: utility per decision against prompts per trip over a sweep of costs.

The CIM under ``cfg.objective`` decides every trip; the node asks ``never``, ``always``, or when
the value of information exceeds each cost ``c`` of the sweep (:mod:`.prompting`).  Every run
meets the same riders (common random numbers: the trips' uniforms and the answers' own stream
are seeded by ``cfg.seed`` and the chunk), so the gain over ``never`` is paired trip by trip.
Per row: prompts per trip and utility per decision (the objective's utility of the true state
after each scooter decision, mean over the trip's decisions; w + wO - C per yield for
``tradeoff``), means with 95 % normal intervals over trips, and -- when the trip is short
enough to enumerate (:func:`.prompting_exact.exact_feasible`) -- the exact values of both.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..model.model_file import WBTModel
from .prompting import AnswerModel, Prompting
from .prompting_exact import exact_feasible, exact_prompting_value
from .run import SimulationConfig, interval, progress_bar, simulate_trips

_METRICS = ("decision_utility", "prompts")


def _runs(costs, kinds, answers) -> list[tuple[str, float, Prompting]]:
    """(policy, cost, prompting) of every run: never, always, then voi at each cost."""
    runs = [("never", math.nan, Prompting("never", kinds, 0.0, answers))]
    runs.append(("always", math.nan, Prompting("always", kinds, 0.0, answers)))
    runs += [("voi", float(c), Prompting("voi", kinds, float(c), answers)) for c in costs]
    return runs


def prompting_sweep(
    model: WBTModel,
    costs,
    cfg: SimulationConfig,
    kinds: tuple[str, ...] = ("intention",),
    answers: AnswerModel | None = None,
    exact: bool = True,
) -> list[dict]:
    """One row per run (never, always, voi at each cost): see the module doc.  ``exact``: also the
    exact values where feasible (NaN otherwise)."""
    answers = AnswerModel() if answers is None else answers
    policy = f"cim-{cfg.objective}"
    why_not = exact_note(cfg)
    runs = _runs(costs, kinds, answers)
    bar = progress_bar(cfg.trips * len(runs), cfg.progress, "wbt simulate prompting")
    values: dict = {}  # the questions' values: independent of the cost, shared by every run
    never_u = None
    rows = []
    for name, cost, prompting in runs:
        got = simulate_trips(model, [policy], replace(cfg, prompting=prompting), bar, _METRICS, values)[policy]
        never_u = got["decision_utility"] if never_u is None else never_u
        u, q, gain = (
            interval(got["decision_utility"]),
            interval(got["prompts"]),
            interval(got["decision_utility"] - never_u),
        )
        row = {
            "policy": name,
            "cost": cost,
            "prompts_per_trip": q["mean"],
            "prompts_ci_low": q["ci_low"],
            "prompts_ci_high": q["ci_high"],
            "utility_per_decision": u["mean"],
            "utility_ci_low": u["ci_low"],
            "utility_ci_high": u["ci_high"],
            "gain_vs_never": gain["mean"],
            "gain_ci_low": gain["ci_low"],
            "gain_ci_high": gain["ci_high"],
            "exact_prompts_per_trip": math.nan,
            "exact_utility_per_decision": math.nan,
        }
        if exact and why_not is None:
            ex = exact_prompting_value(
                model,
                prompting,
                cfg.objective,
                cfg.yield_cost,
                cfg.n_events(),
                cfg.p_robot_yield,
                cfg.report_sd_bins,
                cfg.intentions_stated,
                values,
            )
            row["exact_prompts_per_trip"] = float(ex["prompts"])
            row["exact_utility_per_decision"] = float(ex["decision_utility"])
        rows.append(row)
    if bar is not None:
        bar.close()
    return rows


def exact_note(cfg: SimulationConfig) -> str | None:
    """Why a sweep of ``cfg`` has no exact values (None: it has them)."""
    return exact_feasible(cfg.n_events(), cfg.contributors.mode, cfg.contributors.first, cfg.report_probability)


def pareto_front(rows: list[dict]) -> list[dict]:
    """The rows no other row beats on both axes (fewer or as many prompts, at least the utility)."""
    front = []
    for r in rows:
        dominated = any(
            o is not r
            and o["prompts_per_trip"] <= r["prompts_per_trip"]
            and o["utility_per_decision"] >= r["utility_per_decision"]
            and (o["prompts_per_trip"], o["utility_per_decision"]) != (r["prompts_per_trip"], r["utility_per_decision"])
            for o in rows
        )
        if not dominated:
            front.append(r)
    return sorted(front, key=lambda r: r["prompts_per_trip"])


__all__ = ["exact_note", "pareto_front", "prompting_sweep"]
