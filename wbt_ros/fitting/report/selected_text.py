"""Section 7 in words: the second (selected) model beside the paper's.

Its chosen CPDs and candidates, the issue's targets met and missed, the learning curve (shown
only when a target is missed), its Fig. 5 curves and policies beside the paper model's.
"""

from __future__ import annotations

import numpy as np

from .files import SELECTION_JSON
from .findings import targets_rows
from .policy_text import policy_rows, policy_verdict
from .prose import blocks, fill
from .science_text import nested_lines, shipped_policy_lines
from .tables import cells, curve_ends, last_event, learning_curve_table


def learning_curve_gaps(rows: list) -> str:
    sizes = sorted({r["riders"] for r in rows})

    def gap(n, t, m, ref):
        v = {r["method"]: r["mean"] for r in rows if r["riders"] == n and r["target"] == t and r["metric"] == m}
        return v.get("selected", np.nan) - v.get(ref, np.nan)

    parts = []
    for t, m, ref in (
        ("wellbeing", "log_loss", "logistic"),
        ("wellbeing", "accuracy", "persistence"),
        ("trust", "accuracy", "persistence"),
        ("intention", "accuracy", "persistence"),
    ):
        gaps = [gap(n, t, m, ref) for n in sizes]
        if not all(np.isfinite(gaps)):
            continue
        parts.append(f"{t} {m.replace('_', '-')} (selected - {ref}) by size: " + ", ".join(f"{g:+.3f}" for g in gaps))
    return "; ".join(parts)


def chosen_rows(sel: dict) -> list[str]:
    """One row per CPD: the chosen candidate, its held-out log-likelihood and gain over the paper's."""
    return [
        f"| {row['cpd']} | {row['label']} | {row['loglik']:.1f} | {row['paper_label']} "
        f"({row['paper_loglik']:.1f}) | {row['gain']:+.1f} |"
        for row in sel["chosen"]
    ]


def candidate_rows(sel: dict) -> list[str]:
    """One row per candidate scored, the chosen and the paper's marked."""
    rows = []
    for row in sel["table"]:
        mark = "chosen" if row["chosen"] else ("paper's" if row["paper"] else "")
        crit = " (t[k] marginalised)" if row.get("criterion") == "predictive" else ""
        rows.append(
            f"| {row['cpd']} | {row['label']} | {row['loglik']:.1f}{crit} [{row['ci_low']:.1f}, "
            f"{row['ci_high']:.1f}] | {row['delta_vs_paper']:+.1f} | {row.get('cpd_loglik', row['loglik']):.1f} "
            f"| {mark} |"
        )
    return rows


def target_rows(targets: list) -> list[str]:
    """The issue's targets (:func:`.findings.targets_rows`) as table rows; a missed one in bold."""
    return [
        f"| {label} | {ref_label} | {'-' if v is None else f'{v:.3f}'} | "
        f"{'-' if r is None else f'{r:.3f}'} | {'-' if met is None else ('yes' if met else '**no**')} |"
        for label, ref_label, v, r, met in targets
    ]


def learning_curve_lines(sel: dict, missed: list) -> list[str]:
    """The learning-curve paragraph, said only when a target is missed and a curve was run."""
    if not (missed and sel.get("learning_curve")):
        return []
    folds = int(sel["curve_folds"])
    return blocks().lines(
        "learning_curve",
        train_share=f"{folds - 1}/{folds}",
        curve_repeats=sel["curve_repeats"],
        table=learning_curve_table(sel["learning_curve"]),
        gaps=learning_curve_gaps(sel["learning_curve"]),
    )


def paired_rows(inp, sel: dict) -> tuple[list[str], list[str]]:
    """Fig. 5's curve ends and the policy statements, the paper model's beside the selected one's."""
    pa, sa = curve_ends(inp.curves), curve_ends(sel["curves"])
    curve_rows = [f"| {key} | {pa[key]['w']} | {sa[key]['w']} | {pa[key]['t']} | {sa[key]['t']} |" for key in pa]
    policies = []
    for rp, rs in zip(policy_rows(inp.facts)[2:], policy_rows(sel["facts"])[2:]):
        cp, cs = cells(rp), cells(rs)
        policies.append(f"| {cp[0]} (paper: {cp[1]}) | {cp[2]} | {cs[2]} |")
    return curve_rows, policies


def selected_section(inp) -> list[str]:
    """Section 7's lines (none without a selected model)."""
    sel = inp.selected
    if not sel:
        return []
    ev = inp.evaluation
    targets = targets_rows(ev)
    missed = [t for t in targets if t[4] is False]
    curve_rows, policies = paired_rows(inp, sel)
    meta = sel["selection_meta"]
    return blocks().lines(
        "selected",
        model_label=sel["model_label"],
        model_command=sel["model_command"],
        sel_folds=meta["folds"],
        sel_repeats=meta["repeats"],
        sel_seed=meta["seed"],
        seed=ev["meta"]["seed"],
        chosen_rows=chosen_rows(sel),
        total_gain=f"{sum(r['gain'] for r in sel['chosen']):+.1f}",
        n_candidates=len(sel["table"]),
        fig=inp.figures_rel,
        selection_json=SELECTION_JSON,
        candidate_rows=candidate_rows(sel),
        target_rows=target_rows(targets),
        targets_met=len(targets) - len(missed),
        targets=len(targets),
        learning_curve=learning_curve_lines(sel, missed),
        fig5=sel["fig5"],
        fig6=sel["fig6"],
        fig5_csv=sel["fig5"].replace(".png", ".csv"),
        fig6_csv=sel["fig6"].replace(".png", ".csv"),
        curve_events=last_event(sel["curves"]),
        curve_rows=curve_rows,
        policy_rows=policies,
        policy_verdict=policy_verdict(sel["facts"]),
        shipped_policies=shipped_policy_lines(sel),
        nested=nested_lines(inp.nested, inp.figures_rel),
        optimism=fill("selection_optimism_nested" if inp.nested else "selection_optimism_plain"),
        shipped_note=shipped_note(sel),
    )


def shipped_note(sel: dict) -> str:
    """Whether the model file holds the choices of this re-run (it may predate some candidates)."""
    shipped = sel.get("shipped_choices") or {}
    differ = [
        f"{r['cpd']} ({shipped[r['cpd']]} in the file)"
        for r in sel["chosen"]
        if shipped.get(r["cpd"], r["label"]) != r["label"]
    ]
    if not differ:
        return fill("selection_shipped_same", model_label=sel["model_label"])
    return fill("selection_shipped_differs", model_label=sel["model_label"], n=len(differ), cpds="; ".join(differ))
