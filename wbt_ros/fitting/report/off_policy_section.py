"""Text of the off-policy evaluation: the ``wbt off-policy`` table and the report's section.

Kept apart from :mod:`.reproduction` so the report only appends this section (and its JSON file); the
section's prose is in the report's template (``templates/reproduction.md``).
"""

from __future__ import annotations

from .prose import blocks as report_blocks


def _ci(e: dict, digits: int = 3, signed: bool = False) -> str:
    f = f"+.{digits}f" if signed else f".{digits}f"
    return f"{e['mean']:{f}} [{e['ci_low']:{f}}, {e['ci_high']:{f}}]"


def table_lines(res: dict) -> list[str]:
    """Markdown table: one row per policy (doubly robust estimates; IS and WIS are in the JSON)."""
    lines = [
        "| policy | yields | agrees with logged | w per decision | t per decision | w at trip end | "
        "t at trip end | w vs study: per decision / trip end | t vs study: per decision / trip end |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in res["policies"].items():
        pd, te, vs = r["per_decision"], r["trip_end"], r["vs_study_random"]
        lines.append(
            f"| {name}: {r['description']} | {100 * r['yield_share']:.0f} % | "
            f"{100 * r['agreement_with_logged']:.0f} % | {_ci(pd['wellbeing']['dr'])} | "
            f"{_ci(pd['trust']['dr'])} | {_ci(te['wellbeing']['dr'])} | {_ci(te['trust']['dr'])} | "
            f"{_ci(vs['per_decision_dr']['wellbeing'], signed=True)} / "
            f"{_ci(vs['trip_end_dr']['wellbeing'], signed=True)} | "
            f"{_ci(vs['per_decision_dr']['trust'], signed=True)} / {_ci(vs['trip_end_dr']['trust'], signed=True)} |"
        )
    return lines


def gains_lines(res: dict, base: str = "always_yield") -> list[str]:
    """Markdown table of every policy's paired gain over ``always yield``, per decision and at the
    trip's end (doubly robust; the same resampled riders for both policies), each with its interval."""
    key = f"vs_{base}"
    lines = [
        "| policy | w per decision | w at trip end | t per decision | t at trip end |",
        "|---|---|---|---|---|",
    ]
    for name, r in res["policies"].items():
        if key not in r or name == base.replace("_", "-"):
            continue
        pd, te = r[key]["per_decision_dr"], r[key]["trip_end_dr"]
        lines.append(
            f"| {name} | {_ci(pd['wellbeing'], signed=True)} | {_ci(te['wellbeing'], signed=True)} | "
            f"{_ci(pd['trust'], signed=True)} | {_ci(te['trust'], signed=True)} |"
        )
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
    block = "higher_than" if e["ci_low"] > 0 else "lower_than" if e["ci_high"] < 0 else "not_distinguishable"
    return report_blocks().text(block)


def findings(res: dict, all_stated: bool) -> list[str]:
    """What the numbers say, computed from them (the words: ``templates/reproduction.md``).

    ``all_stated``: every logged scooter decision came with a stated intention
    (:func:`wbt_ros.fitting.off_policy.decisions.every_decision_stated`).
    """
    blocks = report_blocks()
    p = res["policies"]
    out = []
    same = [n for n, r in p.items() if r.get("same_actions_as_follow_intention") and n != "follow-intention"]
    if same:
        why = blocks.text("off_policy_same_actions_why") if all_stated else ""
        out.append(blocks.text("off_policy_same_actions", policies=", ".join(same), why=why))
    for name in ("cim-wellbeing", "cim-trust", "cim-tradeoff", "lookahead", "always-yield", "always-unyield"):
        if name not in p:
            continue
        vs = p[name]["vs_study_random"]
        pd, te = vs["per_decision_dr"], vs["trip_end_dr"]
        values = {}
        for key, e in (
            ("w_decision", pd["wellbeing"]),
            ("t_decision", pd["trust"]),
            ("w_trip", te["wellbeing"]),
            ("t_trip", te["trust"]),
        ):
            values[key], values[f"{key}_ci"] = _significant(e), _ci(e, signed=True)
        out.append(blocks.text("off_policy_vs_random", name=name, **values))
    return out


def _alignment_effect(res: dict, all_stated: bool) -> tuple[list[str], str]:
    """The closing bullet and caveat clause, each said only when the numbers show it: following the
    intention beats the random assignment on w and t per decision; the CIM (U = w, U = t) took
    the same actions as following it; every decision came with a stated intention."""
    p = res["policies"]
    if "follow-intention" not in p:
        return [], ""
    vs = p["follow-intention"]["vs_study_random"]["per_decision_dr"]
    beats = vs["wellbeing"]["ci_low"] > 0 and vs["trust"]["ci_low"] > 0
    cims = [n for n in ("cim-wellbeing", "cim-trust") if n in p]
    reduces = bool(cims) and all_stated and all(p[n].get("same_actions_as_follow_intention") for n in cims)
    blocks = report_blocks()
    bullet = []
    if beats:
        adds_nothing = blocks.text("off_policy_cim_adds_nothing") if reduces else ""
        bullet = blocks.lines("off_policy_alignment_effect", cim_adds_nothing=adds_nothing)
    return bullet, blocks.text("off_policy_cim_reduces") if reduces else ""


def section(res: dict, command: str, json_rel: str, all_stated: bool = True) -> str:
    """Section 8 of the report (prose: ``templates/reproduction.md``, blocks ``off_policy*``).

    ``all_stated``: every logged scooter decision came with a stated intention.
    """
    if "error" in res:
        return report_blocks().text("off_policy_impossible", error=res["error"]) + "\n"
    m = res["meta"]
    e = float(m["propensity"])
    bullet, cim_reduces = _alignment_effect(res, all_stated)
    estimators = [
        line
        for p in ("follow-intention", "always-yield", "study-random")
        if p in res["policies"]
        for line in estimator_lines(res, p) + [""]
    ]
    text = report_blocks().text(
        "off_policy",
        command=command,
        seed=m["seed"],
        json=json_rel,
        propensity=f"{e:g}",
        yield_share=f"{100 * m['logged_yield_share']:.1f}",
        decisions=m["decisions"],
        riders=m["riders"],
        trip_weight=f"{1 / e**2:g}",
        decision_weight=f"{1 / e:g}",
        folds=m["folds"],
        yield_cost=f"{m['yield_cost']:g}",
        horizon=m["horizon"],
        bootstrap=m["bootstrap"],
        table=table_lines(res),
        gains=gains_lines(res),
        estimators=estimators,
        findings=findings(res, all_stated),
        alignment_effect=bullet,
        cim_reduces=cim_reduces,
    )
    return text + "\n"
