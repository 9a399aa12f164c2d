"""Section 10 of the report: the value of asking for the intention on the study (issue 32).

Kept apart from :mod:`.reproduction` (which only appends this section, its figure and its JSON
file); the prose is the template ``templates/value_of_asking.md``; every number is computed by
:mod:`wbt_ros.fitting.off_policy.value_of_asking`.
"""

from __future__ import annotations

import json
from pathlib import Path

from ...files import write_atomic
from ...model.model_file import WBTModel
from ..off_policy.value_of_asking import BOOTSTRAP, value_of_asking
from ..off_policy.value_of_asking_figure import asking_figure
from .files import VALUE_OF_ASKING_FIG, VALUE_OF_ASKING_JSON
from .markdown_template import Blocks

#: The trade-off objective is shown at this yield cost (the paper's Fig. 6 switches near 0.2).
YIELD_COST = 0.1
OBJECTIVES = (("wellbeing", 0.0), ("trust", 0.0), ("tradeoff", YIELD_COST))

_blocks: Blocks | None = None


def _template() -> Blocks:
    global _blocks
    if _blocks is None:
        _blocks = Blocks.packaged("value_of_asking.md")
    return _blocks


def _ci(e: dict) -> str:
    return f"{e['mean']:.4f} [{e['ci_low']:.4f}, {e['ci_high']:.4f}]"


def _name(r: dict) -> str:
    return r["objective"] + (f" (C = {r['yield_cost']:g})" if r["objective"] == "tradeoff" else "")


def table_lines(res: dict) -> list[str]:
    lines = [
        "| objective | recommendation changed | uninformed yields | realised value | expected value (VOI) | "
        "realised where changed |",
        "|---|---|---|---|---|---|",
    ]
    for r in res["results"]:
        lines.append(
            _template().text(
                "value_of_asking_row",
                objective=_name(r),
                changed=f"{r['changed_count']} / {r['decisions']}: {_ci(r['changed'])}",
                uninformed_yield=f"{100 * r['uninformed_yield_share']:.0f} %",
                realised=_ci(r["realised_value"]),
                expected=_ci(r["expected_value"]),
                changed_value=_ci(r["changed_value"]),
            )
        )
    return lines


def findings(res: dict) -> list[str]:
    return [
        _template().text(
            "value_of_asking_finding",
            objective=_name(r),
            changed_count=r["changed_count"],
            decisions=r["decisions"],
            changed_share=f"{100 * r['changed']['mean']:.0f} %",
            realised=_ci(r["realised_value"]),
            changed_value=_ci(r["changed_value"]),
            expected=_ci(r["expected_value"]),
        )
        for r in res["results"]
    ]


def value_of_asking_part(
    df, model: WBTModel, model_label: str, figures_dir: Path, command: str, rel: str, seed: int
) -> str:
    """Run the measurement, write its figure and JSON into ``figures_dir``, return the section's markdown."""
    try:
        res = value_of_asking(df, model, OBJECTIVES, BOOTSTRAP, seed)
    except ValueError as exc:  # e.g. a log without stated intentions
        return _template().text("value_of_asking_impossible", error=str(exc)) + "\n"
    write_atomic(figures_dir / VALUE_OF_ASKING_JSON, json.dumps(res, indent=1) + "\n")
    m = res["meta"]
    title = (
        f"Knowing the stated intention, at the study's {m['stated_decisions']} decisions ({m['riders']} riders)\n"
        f"model {model_label}; 95 % rider-bootstrap intervals"
    )
    asking_figure(res, figures_dir / VALUE_OF_ASKING_FIG, title, force=True)
    text = _template().text(
        "value_of_asking",
        command=command,
        yield_cost=f"{YIELD_COST:g}",
        seed=seed,
        json=f"{rel}/{VALUE_OF_ASKING_JSON}",
        figure=f"{rel}/{VALUE_OF_ASKING_FIG}",
        stated=m["stated_decisions"],
        riders=m["riders"],
        model=model_label,
        level=95,
        bootstrap=m["bootstrap"],
        table=table_lines(res),
        findings=findings(res),
    )
    return text + "\n"
