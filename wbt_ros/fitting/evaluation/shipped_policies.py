"""The policies of a shipped model, side by side with another's: what a deployer needs to know.

For each objective (``U = w``, ``U = t``) and, for a model whose intention depends on the
rider's previous stated intention (``ip``), for each ``ip`` state (none, unyield, yield), from
the model's prior belief: the recommended action and its margin ``EU(yield) - EU(unyield)``
(negative = unyield) with no other evidence, with the rider's stated intention known, and with
``w[k-1]`` known (each bin).  A model without ``ip`` has one row per objective (its three
states coincide).  Computed with the engine's own decision rule (the numbers the node publishes).
"""

from __future__ import annotations

from ...engine import CompiledModel, prior
from ...engine.belief import condition_on_bin, condition_on_intention
from ...engine.decision import expected_utilities
from ...model.definition import ACTION_STATES, N_BINS
from ...model.model_file import WBTModel

IP_NAMES = ("none", "unyield", "yield")
OBJECTIVES = ("wellbeing", "trust")


def _cell(eu) -> dict:
    gap = float(eu[1] - eu[0])
    return {"action": ACTION_STATES[int(gap >= 0)], "gap": gap}


def policy_table(model: WBTModel) -> list[dict]:
    """One row per (objective, ip state): ``none``, ``intention`` {unyield, yield}, ``w_prev`` (6 cells)."""
    cm = CompiledModel.from_model(model)
    b = prior(cm)
    contexts = range(3) if cm.uses_previous_intention else range(1)
    rows = []
    for objective in OBJECTIVES:
        for ctx in contexts:
            by_i = {}
            for i, name in enumerate(ACTION_STATES):
                bi = condition_on_intention(cm, b, i, ctx)
                by_i[name] = _cell(expected_utilities(cm, bi, objective, 0.0, i, ctx))
            by_w = [
                _cell(expected_utilities(cm, condition_on_bin(b, "w", x), objective, 0.0, None, ctx))
                for x in range(N_BINS)
            ]
            rows.append(
                {
                    "objective": objective,
                    "previous_intention": IP_NAMES[ctx] if cm.uses_previous_intention else "any",
                    "none": _cell(expected_utilities(cm, b, objective, 0.0, None, ctx)),
                    "intention": by_i,
                    "w_prev": by_w,
                }
            )
    return rows


def table_lines(tables: dict[str, list[dict]]) -> list[str]:
    """Markdown rows ``| model | U | previous intention | no evidence | intention unyield / yield | w[k-1] bins |``."""
    lines = [
        "| model | U | previous stated intention | no evidence | intention unyield | intention yield | "
        "w[k-1] known, bins 0..5 (EU gap yield - unyield) |",
        "|---|---|---|---|---|---|---|",
    ]

    def fmt(c: dict) -> str:
        return f"{c['action']} ({c['gap']:+.4f})"

    for label, rows in tables.items():
        for r in rows:
            w = ", ".join(f"{c['gap']:+.3f}" + ("" if c["action"] == "yield" else " **u**") for c in r["w_prev"])
            lines.append(
                f"| {label} | {'w' if r['objective'] == 'wellbeing' else 't'} | {r['previous_intention']} | "
                f"{fmt(r['none'])} | {fmt(r['intention']['unyield'])} | {fmt(r['intention']['yield'])} | {w} |"
            )
    return lines
