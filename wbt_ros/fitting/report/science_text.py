"""Section 5's decomposition of the paper's low-well-being rule and section 7's nested selection
and policy tables: the results of :mod:`..paper.rule_decomposition`, :mod:`..selection.nested`
and :mod:`..evaluation.shipped_policies` turned into the template's values (prose:
``templates/reproduction.md``)."""

from __future__ import annotations

from ..evaluation.shipped_policies import table_lines as shipped_policy_table
from ..paper.reported import PAPER_LOW_WELLBEING_UNYIELD
from ..selection.nested import BASELINES, CLAIMS, FIXED_MODELS, OPTIMISTIC, RULES, claim_verdict, nested_name
from .files import NESTED_JSON
from .findings import unyield_bins
from .policy_text import bin_range
from .prose import blocks, fill


def fitted_utility_lines(selected: dict | None) -> list[str]:
    """Where the paper's w[k-1] rule comes from: the four-row decomposition (:mod:`.paper_rule`),
    present when a selected model is reported (its inputs carry the data's event arrays)."""
    d = (selected or {}).get("paper_rule")
    if not d:
        return []
    rows = []
    for r in d["rows"]:
        gaps = ", ".join(f"{g:+.4f}" for g in r["eu_gap"])
        rows.append(f"| {r['row']} | {gaps} | {', '.join(unyield_bins(r['actions'])) or fill('never')} |")
    g = [r["eu_gap"][0] for r in d["rows"]]  # the lowest bin: full, their transitions, their table, hybrid, ours
    if g[1] < 0 and g[2] < 0 and g[4] >= 0:
        verdict = fill(
            "paper_rule_table",
            g_full=f"{g[0]:+.4f}",
            g_transitions=f"{g[1]:+.4f}",
            g_table=f"{g[2]:+.4f}",
            g_hybrid=f"{g[3]:+.4f}",
            g_ours=f"{g[4]:+.4f}",
            share=f"{abs(g[3]) / max(abs(g[2]), 1e-12):.0%}",
            d_theirs=f"{g[0] - g[1]:+.4f}",
            d_ours=f"{g[3] - g[4]:+.4f}",
            low=d["authors_rows_lowest_bin"],
        )
    else:
        verdict = fill("paper_rule_unattributed", g_full=f"{g[0]:+.4f}", g_hybrid=f"{g[3]:+.4f}", g_ours=f"{g[4]:+.4f}")
    return blocks().lines(
        "fitted_utility",
        bin_range_spaced=bin_range(" .. "),
        rows=rows,
        paper_low_w=f"{PAPER_LOW_WELLBEING_UNYIELD:g}",
        authors_rows=d["authors_rows"],
        authors_low=d["authors_rows_lowest_bin"],
        ess=f"{d['ess']:g}",
        utility=", ".join(f"{u:.3f}" for u in d["their_utility"]),
        verdict=verdict,
    )


def shipped_policy_lines(selected: dict | None) -> list[str]:
    """Every shipped model's policies per objective and previous stated intention, and what differs."""
    tables = (selected or {}).get("policy_tables")
    if not tables:
        return []
    notes = []
    for label, rows in tables.items():
        for r in rows:
            if r["previous_intention"] != "any" and r["none"]["action"] != "yield":
                notes.append(
                    fill(
                        "policy_ip_unyield",
                        model=label,
                        ip=r["previous_intention"],
                        u="w" if r["objective"] == "wellbeing" else "t",
                        gap=f"{r['none']['gap']:+.4f}",
                    )
                )
    notes = notes or [fill("policy_ip_none")]
    return blocks().lines("shipped_policies", table=shipped_policy_table(tables), notes=notes)


def nested_lines(nested: dict | None, fig: str) -> list[str]:
    """Section 7's headline: the nested selection (:mod:`.nested_selection`) against the baselines."""
    if not nested:
        return []
    m = nested["meta"]
    claims = {(c["target"], c["model"]): c for c in nested["claims"] if (c["target"], c["baseline"]) in CLAIMS}
    rows, verdicts = [], []
    for rule in RULES:
        name = nested_name(rule)
        for target, base in CLAIMS:
            c = claims.get((target, name))
            if c is None:
                continue
            opt = claims.get((target, OPTIMISTIC))
            mine, ref = nested["models"][name][target], nested["models"][base][target]
            word = claim_verdict(c)
            rows.append(
                f"| {target} | {rule} | {mine['log_loss']:.3f} [{mine['ci_low']:.3f}, {mine['ci_high']:.3f}] | {base} "
                f"{ref['log_loss']:.3f} | {c['difference']:+.4f} [{c['ci_low']:+.4f}, {c['ci_high']:+.4f}] | "
                f"{c['better_in_repeats']} of {len(c['per_repeat'])} | {word} | "
                f"{'-' if opt is None else format(opt['difference'], '+.4f')} |"
            )
            if rule == "best":
                interval = f"[{c['ci_low']:+.4f}, {c['ci_high']:+.4f}]"
                verdicts.append((word, f"{target} {word} ({c['difference']:+.4f} {interval} nats against {base})"))
    spread = "; ".join(f"{key} {s['distinct']}" for key, s in nested["spread"].get("best", {}).items())
    count = {w: sum(1 for v, _ in verdicts if v == w) for w in ("better", "tie", "worse")}
    verdict = fill(
        "nested_verdict",
        better=count["better"],
        ties=count["tie"],
        worse=count["worse"],
        n=len(verdicts),
        details="; ".join(text for _, text in verdicts),
    )
    all_rows, all_verdict = _every_baseline(nested)
    return blocks().lines(
        "nested",
        all_rows=all_rows,
        all_verdict=all_verdict,
        inner_folds=m["inner_folds"],
        inner_repeats=m["inner_repeats"],
        inner_seed=m["inner_seed"],
        outer_folds=m["outer_folds"],
        outer_repeats=m["outer_repeats"],
        seed=m["seed"],
        bootstrap=m["bootstrap"],
        fig=fig,
        nested_json=NESTED_JSON,
        rows=rows,
        verdict=verdict,
        n_outer=m["outer_folds"] * m["outer_repeats"],
        spread=spread,
    )


def _every_baseline(nested: dict) -> tuple[list[str], str]:
    """Rows of every (model, target, baseline) claim for the nested rule *best*, the paper's DBN and
    the shipped selection, and the count of verdicts."""
    by = {(c["target"], c["model"], c["baseline"]): c for c in nested["claims"]}
    rows, words, worse = [], [], []
    for name in (nested_name("best"), *FIXED_MODELS):
        for target, bases in BASELINES.items():
            for base in bases:
                c = by.get((target, name, base))
                if c is None or name not in nested["models"] or base not in nested["models"]:
                    continue
                word = claim_verdict(c)
                words.append(word)
                if word == "worse":
                    worse.append(f"{name} on {target} against {base}")
                rows.append(
                    f"| {target} | {name} | {nested['models'][name][target]['log_loss']:.4f} | {base} | "
                    f"{nested['models'][base][target]['log_loss']:.4f} | {c['difference']:+.4f} "
                    f"[{c['ci_low']:+.4f}, {c['ci_high']:+.4f}] | {word} |"
                )
    verdict = fill(
        "nested_all_verdict",
        why=_why_not_logistic(nested, by),
        n=len(words),
        better=words.count("better"),
        ties=words.count("tie"),
        worse=words.count("worse"),
        worse_list="; ".join(worse) or fill("never"),
    )
    return rows, verdict


def _why_not_logistic(nested: dict, by: dict) -> str:
    """The reason the nested selection misses logistic regression on w (said only when it does)."""
    name = nested_name("best")
    c, opt = by.get(("wellbeing", name, "logistic")), by.get(("wellbeing", OPTIMISTIC, "logistic"))
    if c is None or opt is None or claim_verdict(c) == "better":
        return fill("nested_why_none")
    spread = nested["spread"].get("best", {}).get("r_dbn/w[k]", {"distinct": 0, "counts": {}})
    pooled = sum(n for label, n in spread["counts"].items() if label.startswith("logit_pooled"))
    return fill(
        "nested_why",
        opt_w=f"{opt['difference']:+.4f}",
        nest_w=f"{c['difference']:+.4f}",
        gap_w=f"{c['difference'] - opt['difference']:.4f}",
        distinct=spread["distinct"],
        n_outer=nested["meta"]["outer_folds"] * nested["meta"]["outer_repeats"],
        n_pooled=pooled,
    )
