"""Text of the off-policy evaluation: the ``wbt off-policy`` table and the report's section.

Kept apart from :mod:`.report` so the report only appends this section (and its JSON file).
"""

from __future__ import annotations

OFF_POLICY_JSON = "off_policy.json"


def _ci(e: dict, digits: int = 3, signed: bool = False) -> str:
    f = f"+.{digits}f" if signed else f".{digits}f"
    return f"{e['mean']:{f}} [{e['ci_low']:{f}}, {e['ci_high']:{f}}]"


def table_lines(res: dict) -> list[str]:
    """Markdown table: one row per policy (doubly robust estimates; IS and WIS are in the JSON)."""
    lines = ["| policy | yields | agrees with logged | w per decision | t per decision | w at trip end | "
             "t at trip end | w vs study: per decision / trip end | t vs study: per decision / trip end |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in res["policies"].items():
        pd, te, vs = r["per_decision"], r["trip_end"], r["vs_study_random"]
        lines.append(f"| {name}: {r['description']} | {100 * r['yield_share']:.0f} % | "
                     f"{100 * r['agreement_with_logged']:.0f} % | {_ci(pd['wellbeing']['dr'])} | "
                     f"{_ci(pd['trust']['dr'])} | {_ci(te['wellbeing']['dr'])} | {_ci(te['trust']['dr'])} | "
                     f"{_ci(vs['per_decision_dr']['wellbeing'], signed=True)} / "
                     f"{_ci(vs['trip_end_dr']['wellbeing'], signed=True)} | "
                     f"{_ci(vs['per_decision_dr']['trust'], signed=True)} / {_ci(vs['trip_end_dr']['trust'], signed=True)} |")
    return lines


def estimator_lines(res: dict, policy: str) -> list[str]:
    """All estimators side by side for one policy (how much the estimate depends on the estimator)."""
    r = res["policies"][policy]
    out = [f"| {policy} | estimator | w | t |", "|---|---|---|---|"]
    for where, names in (("per decision", ("is", "wis", "dr", "dm")), ("trip end", ("is", "wis", "dr"))):
        part = r["per_decision" if where == "per decision" else "trip_end"]
        for n in names:
            out.append(f"| {where} | {n.upper()} | {_ci(part['wellbeing'][n])} | {_ci(part['trust'][n])} |")
    return out


def _significant(e: dict) -> str:
    return "higher than" if e["ci_low"] > 0 else "lower than" if e["ci_high"] < 0 else "not distinguishable from"


def findings(res: dict) -> list[str]:
    """What the numbers say, computed from them (no hand-written conclusions)."""
    p = res["policies"]
    out = []
    same = [n for n, r in p.items() if r.get("same_actions_as_follow_intention") and n != "follow-intention"]
    if same:
        out.append(f"* {', '.join(same)} take the same action as *follow the stated intention* at every study "
                   "decision (the study asked the intention before every decision, and these policies align with "
                   "it), so their rows are identical to it.")
    for name in ("cim-wellbeing", "cim-trust", "cim-tradeoff", "lookahead", "always-yield", "always-unyield"):
        if name not in p:
            continue
        vs = p[name]["vs_study_random"]
        te = vs["trip_end_dr"]
        out.append(f"* {name}: well-being per decision {_significant(vs['per_decision_dr']['wellbeing'])} the "
                   f"study's random assignment ({_ci(vs['per_decision_dr']['wellbeing'], signed=True)}), trust "
                   f"{_significant(vs['per_decision_dr']['trust'])} it ({_ci(vs['per_decision_dr']['trust'], signed=True)}); "
                   f"at the trip end w {_significant(te['wellbeing'])} it ({_ci(te['wellbeing'], signed=True)}), t "
                   f"{_significant(te['trust'])} it ({_ci(te['trust'], signed=True)}).")
    return out


def section(res: dict, command: str, json_rel: str) -> str:
    m = res["meta"]
    lines = [
        "",
        "## 7. Off-policy evaluation: would the recommendation have helped the study's riders?",
        "",
        f"Made by: `{command}` (the same numbers: `wbt off-policy --data \"$WBT_STUDY_DATA\" --seed {m['seed']}`). "
        f"Full results: [`{json_rel}`]({json_rel}). The paper reports no such figure; this is our own analysis.",
        "",
        f"The study assigned the scooter's action by design (balanced conditions; propensity P(yield) = "
        f"{m['propensity']:g} for every decision, independent of the rider and of the stated intention; the data's "
        f"share of yields is {100 * m['logged_yield_share']:.1f} % of {m['decisions']} decisions of {m['riders']} "
        "riders). So the answers the riders gave after each scooter event can be reweighted to estimate what a "
        "different policy would have produced: importance sampling (IS), its self-normalised form (WIS) and a "
        "doubly robust estimate (DR: the held-out model's prediction from the rider's measured state, corrected by "
        "the weighted residuals). **Per decision**: one decision changed, the rider's history as it happened. "
        "**Trip end**: the answer after the rider's second scooter event with the policy taking both decisions "
        "(IS weights 0 or 4: only riders whose two logged actions both match count; the sequential DR of Jiang and "
        "Li (2016) rolls the model through the robot event and the next intention in between). Held out: "
        f"{m['folds']}-fold by rider (seed {m['seed']}); the CIM policies and the outcome model for a rider are "
        "fitted without that rider. Policies see what the node sees: its belief filtered on the logged actions and "
        f"stated intentions (no self-reports) and the stated intention. C = {m['yield_cost']:g} for the trade-off "
        f"CIM; the look-ahead plans H = {m['horizon']} events with the study's robot/scooter alternation and "
        f"stated intentions. Outcomes on [0, 1] (bin values); intervals: {m['bootstrap']} bootstrap resamples of "
        "riders (fold models fixed), 2.5-97.5 %. 'vs study' = paired difference (same resampled riders) to the "
        "logged random assignment.",
        "",
        "Doubly robust estimates, on [0, 1]:",
        "",
        *table_lines(res),
        "",
        "Every estimator for some of the policies (all of them are in the JSON):",
        "",
        *[line for p in ("follow-intention", "always-yield", "study-random") if p in res["policies"]
          for line in estimator_lines(res, p) + [""]],
        "What it says:",
        "",
        *findings(res),
        "* Following the stated intention beating the random assignment is the alignment effect the study "
        "already shows (the summary table's Welch test: well-being and trust higher after aligned actions); in this "
        "design, where every decision comes with a stated intention, the CIM adds nothing beyond it. What the "
        "model would add without stated intentions cannot be estimated here (the study always asked).",
        "* Caveats: these are effects of the *scooter's action* on the *next* answer, in an online study with "
        "pictured scenarios; weights are large (0/2 per decision, 0/4 per trip), so intervals are wide; the "
        "policies differ only through yield/unyield, and the CIM under U = w or U = t reduces to following the "
        "intention whenever the intention is stated, as in every study decision. The shipped-model row is "
        "in-sample (the shipped model was fitted on all riders).",
        "",
    ]
    return "\n".join(lines) + "\n"
