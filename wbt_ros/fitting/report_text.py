"""docs/REPRODUCTION.md's text: the results turned into the values of ``templates/reproduction.md``.

The prose lives in the template; this module hands it what it says -- every count from the
data actually read, every verdict ("beats", "the same", "not so", "k of n targets met") from a
comparison of the numbers (:mod:`.report_findings`), the tables (:mod:`.report_tables`).
:func:`render` is a pure function of :class:`~.report.ReportInputs`.
"""

from __future__ import annotations

import json

import numpy as np

from ..model.definition import BIN_VALUES, R_DBN_CPDS
from ..model.model_file import WBTModel
from .evaluation_summary import SELECTED_LABEL, metric_rows
from .markdown_template import Blocks
from .nested_selection import CLAIMS, RULES, nested_name
from .paper_figures import (
    PAPER_ACCURACY,
    PAPER_LOGLIK,
    PAPER_LOW_WELLBEING_UNYIELD,
    PAPER_TRADEOFF_BAND,
    PAPER_TRADEOFF_COST,
)
from .report_files import EVALUATION_JSON, FIG5, FIG6, NESTED_JSON, SELECTION_JSON
from .report_findings import (
    TRADEOFF_TOLERANCE,
    beats_on_all,
    fig5_directions,
    majority_share,
    metric,
    paper_low_w_bins,
    rising,
    targets_rows,
    unyield_bins,
)
from .report_tables import (
    bin_label,
    cells,
    ci,
    curve_ends,
    curve_summary,
    last_event,
    learning_curve_table,
    loglik_table,
    metric_table,
    pct0,
    protocol_rows,
    stats_rows,
)
from .shipped_policies import table_lines as shipped_policy_table
from .stats import PAPER as PAPER_TESTS

TEMPLATE = "reproduction.md"
#: The paper's Pearson r(df) over rides: df = rides - 2.
PAPER_CORR_DF = int(PAPER_TESTS["trust_wellbeing_corr"].df)
RIDES_IMPLIED_BY_PAPER = PAPER_CORR_DF + 2
NUMBER_WORDS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine", 10: "ten"}

_blocks: Blocks | None = None


def blocks() -> Blocks:
    """The report template (read once per process)."""
    global _blocks
    if _blocks is None:
        _blocks = Blocks.packaged(TEMPLATE)
    return _blocks


def _t(block: str, **values) -> str:
    return blocks().text(block, **values)


# --- number formats ---------------------------------------------------------------------------


# --- results looked up --------------------------------------------------------------------------


# --- the summary and section 1 ---------------------------------------------------------------------


def stats_gap(stats) -> str:
    with_paper = [r for r in stats if r.paper is not None and r.kind == "welch"]
    if not with_paper:
        return ""
    dt = max(abs(r.statistic - r.paper.statistic) for r in with_paper)
    ddf = max(abs(r.df - r.paper.df) for r in with_paper)
    return _t("stats_gap", dt=f"{dt:.2f}", ddf=f"{ddf:.1f}")


def paper_rides_note(rides: int) -> str:
    if rides == RIDES_IMPLIED_BY_PAPER:
        return _t("rides_as_paper", paper_corr_df=PAPER_CORR_DF)
    return _t("rides_unlike_paper", paper_corr_df=PAPER_CORR_DF, paper_rides=RIDES_IMPLIED_BY_PAPER)


def auc_per_fold(one: dict) -> str:
    e = one["intention"].get("auc_per_fold")
    return "-" if e is None else f"{e['mean']:.2f} [{e['ci_low']:.2f}, {e['ci_high']:.2f}]"


def intention_text(ev: dict, counts: dict) -> str:
    """Section 1's intention paragraph, its conclusion chosen from the per-fold AUC."""
    one = ev["one_step"]["intention"]
    maj = majority_share(ev)
    acc = one["accuracy"]["mean"]
    pooled, per_fold = one["auc"], one.get("auc_per_fold")
    in_sample = counts.get("in_sample_auc")
    per_fold_text = ""
    if per_fold is not None:
        no_signal = per_fold["ci_low"] <= 0.5 <= per_fold["ci_high"] or per_fold["mean"] < 0.55
        if per_fold["ci_high"] < 0.5:
            verdict = _t("intention_below_chance")
        elif no_signal:
            shown = in_sample is not None and np.isfinite(in_sample)
            verdict = _t(
                "intention_no_signal", in_sample=_t("intention_in_sample", auc=f"{in_sample:.2f}") if shown else ""
            )
        else:
            verdict = _t("intention_some_signal")
        folds = int(ev["meta"]["folds"])
        per_fold_text = _t(
            "intention_per_fold",
            per_fold_ci=f"{per_fold['mean']:.2f} [{per_fold['ci_low']:.2f}, {per_fold['ci_high']:.2f}]",
            n_fold_models=NUMBER_WORDS.get(folds, str(folds)),
            verdict=verdict,
        )
    return _t(
        "intention",
        accuracy=f"{100 * acc:.1f} %",
        majority=f"{100 * maj:.1f} %",
        comparison=_t("intention_no_better" if acc <= maj + 0.005 else "intention_better"),
        pooled=f"{pooled['mean']:.2f}",
        per_fold=per_fold_text,
        paper_acc=pct0(PAPER_ACCURACY["intention"]),
        split=f"{100 * maj:.0f}/{100 * (1 - maj):.0f}",
    )


# --- section 2 ------------------------------------------------------------------------------------


def numbers_say(ev: dict) -> list[str]:
    """Section 2's findings, each computed from the tables."""
    lines = []
    for target, name in (("wellbeing", "well-being"), ("trust", "trust")):
        all_better, worse = beats_on_all(ev, "logistic", "dbn", target)
        lr = {m: metric(ev, "logistic", "one_step", target, m) for m in ("log_loss", "accuracy", "mae")}
        db = {m: metric(ev, "dbn", "one_step", target, m) for m in ("log_loss", "accuracy", "mae")}
        if lr["log_loss"] is None:
            continue
        verdict = _t("logistic_beats_all") if all_better else _t("logistic_beats_some", worse=", ".join(worse))
        values = {f"lr_{k}": f"{v:.3f}" for k, v in lr.items()} | {f"dbn_{k}": f"{v:.3f}" for k, v in db.items()}
        lines.append(_t("numbers_logistic", Target=name.capitalize(), verdict=verdict, **values))
    for target, name in (("wellbeing", "well-being"), ("trust", "trust")):
        rows = [(m, x["accuracy"]["mean"]) for m, st, tg, x in metric_rows(ev) if tg == target and st == "one_step"]
        if rows:
            best = max(rows, key=lambda r: r[1])
            lines.append(_t("numbers_best_accuracy", target=name, method=best[0], value=f"{best[1]:.3f}"))
    for target in ("wellbeing", "trust", "intention"):
        rows = [(m, x["log_loss"]["mean"]) for m, st, tg, x in metric_rows(ev) if tg == target and st == "open_loop"]
        if rows:
            best = min(rows, key=lambda r: r[1])
            lines.append(_t("numbers_best_open_loop", target=target, method=best[0], value=f"{best[1]:.3f}"))
    pers = metric(ev, "persistence", "one_step", "intention", "log_loss")
    dbn = metric(ev, "dbn", "one_step", "intention", "log_loss")
    if pers is not None and dbn is not None:
        better = _t("persistence_better" if pers < dbn else "dbn_better")
        lines.append(_t("numbers_intention_persistence", persistence=f"{pers:.3f}", dbn=f"{dbn:.3f}", better=better))
    return lines


# --- section 3 ------------------------------------------------------------------------------------


NETWORK_LABELS = (("r_dbn", "scooter"), ("o_dbn", "robot"))


def winner_summary(ll: dict) -> str:
    parts = []
    for network, label in NETWORK_LABELS:
        w = ll["winner"][network]
        parts.append(f"{label} network: {_t('winner_summary_paper') if w == network else w}")
    return "; ".join(parts)


def winner_text(ll: dict, counts: dict) -> str:
    parts = []
    beaten = False
    for network, label in NETWORK_LABELS:
        if ll["winner"][network] == network:
            parts.append(_t("winner_paper", network=label))
        else:
            beaten = True
            e = ll["alternatives"][ll["winner"][network]]
            better = [
                n
                for n, a in ll["alternatives"].items()
                if a["network"] == network and a["delta_vs_paper_structure"] > 0
            ]
            parts.append(
                _t(
                    "winner_other",
                    network=label,
                    description=e["description"],
                    delta=f"{e['delta_vs_paper_structure']:+.1f}",
                    better=", ".join(better),
                )
            )
    if beaten:
        parts.append(_t("winner_why", r_transitions=counts["r_transitions"], o_transitions=counts["o_transitions"]))
    return " ".join(parts)


# --- section 4: Fig. 5 ------------------------------------------------------------------------------


def curve_text(curves: list) -> str:
    w_ok, o_ok = fig5_directions(curves)
    last = last_event(curves)
    ends = {(r["action"], r["aligned"]): r for r in curves if r["event"] == last}
    hi = max(ends, key=lambda k: ends[k]["t"])
    lo = min(ends, key=lambda k: ends[k]["t"])

    def name(k):
        return f"{k[0]} + {'aligned' if k[1] else 'not aligned'}"

    [wo] = [s for s in R_DBN_CPDS if s.variable == "wO[k]"]
    return _t(
        "curve_text",
        w_same=_t("same" if w_ok else "not_so"),
        t_high=name(hi),
        t_high_value=f"{ends[hi]['t']:.3f}",
        t_low=name(lo),
        t_low_value=f"{ends[lo]['t']:.3f}",
        wo_same=_t("same" if o_ok else "not_so"),
        wo_alignment=_t("wo_ignores_alignment") if "al[k]" not in wo.parents else "",
    )


# --- section 5: policies ------------------------------------------------------------------------------


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _bin_range(sep: str = "..") -> str:
    return f"{bin_label(0)}{sep}{bin_label(len(BIN_VALUES) - 1)}"


def policy_rows(facts: dict) -> list[str]:
    """The paper's policy statements against ``facts`` (:func:`.figures.policy_facts`)."""
    f = facts
    low = unyield_bins(f["by_w_prev"]["wellbeing"])
    flips = f["tradeoff"]["no_evidence_switch_costs"]
    threshold = f["tradeoff_threshold"]["none"]
    thr = f["tradeoff_threshold"]["by_w_prev"]
    single_flip = len(flips) == 1 and f["tradeoff"]["no_evidence_at_zero_cost"] == "yield"
    t_same = all(a == "yield" for a in f["by_t_prev"]["wellbeing"])
    tw_same = all(a == "yield" for a in f["by_w_prev"]["trust"]) and all(a == "yield" for a in f["by_t_prev"]["trust"])
    band_low, band_high = PAPER_TRADEOFF_BAND
    values = {
        "paper_low_w": f"{PAPER_LOW_WELLBEING_UNYIELD:g}",
        "paper_cost": f"{PAPER_TRADEOFF_COST:g}",
        "paper_band_low": f"{band_low:g}",
        "paper_band_high": f"{band_high:g}",
        "bin_range": _bin_range(),
        "ours_low_w": _t("unyield_when", bins=", ".join(low)) if low else _t("always_yield"),
        "gaps_w": ", ".join(f"{g:+.3f}" for g in f["eu_gap_by_w_prev"]["wellbeing"]),
        "same_low_w": _yes(low == paper_low_w_bins()),
        "ours_t_prev": _t("always_yield") if t_same else ", ".join(f["by_t_prev"]["wellbeing"]),
        "same_t_prev": _yes(t_same),
        "ours_trust_prev": _t("always_yield") if tw_same else _t("policy_changes"),
        "same_trust_prev": _yes(tw_same),
        "ours_tradeoff": (
            _t("yield_below_threshold", threshold=f"{threshold:.3f}")
            if single_flip
            else _t("switches_at", flips=str(flips))
        ),
        "same_tradeoff": _yes(len(flips) == 1 and abs(threshold - PAPER_TRADEOFF_COST) <= TRADEOFF_TOLERANCE),
        "thresholds_by_bin": ", ".join(f"{bin_label(k)}: {c:.3f}" for k, c in enumerate(thr)),
        "same_tradeoff_by_w": _tradeoff_by_w_verdict(thr),
    }
    for obj, u in (("wellbeing", "w"), ("trust", "t")):
        values[f"no_evidence_{u}"] = f["no_evidence"][obj]
        values[f"gap_no_evidence_{u}"] = f"{f['eu_gap_no_evidence'][obj]:+.3f}"
        values[f"same_no_evidence_{u}"] = _yes(f["no_evidence"][obj] == "yield")
        bi = f["by_intention"][obj]
        values[f"intention_{u}_unyield"], values[f"intention_{u}_yield"] = bi["unyield"], bi["yield"]
        values[f"same_intention_{u}"] = _yes(bi == {"unyield": "unyield", "yield": "yield"})
    return blocks().lines("policy_rows", **values)


def _tradeoff_by_w_verdict(thr) -> str:
    """The paper: yield up to ~band_low, unyield in the band unless w is very high.  "yes": our
    threshold rises with w[k-1] and spans the band; "partly": some bins' thresholds lie in the
    band; "no": none does."""
    band_low, band_high = PAPER_TRADEOFF_BAND
    if rising(thr) and min(thr) >= band_low - TRADEOFF_TOLERANCE and max(thr) >= band_high:
        return "yes"
    if any(band_low - TRADEOFF_TOLERANCE <= c <= band_high for c in thr):
        return _t("partly")
    return "no"


def _differing(facts: dict) -> int:
    return sum(1 for r in policy_rows(facts)[2:] if r.rstrip(" |").endswith("| no"))


def policy_verdict(facts: dict) -> str:
    rows = policy_rows(facts)[2:]
    differ = _differing(facts)
    return _t("all_reproduced") if differ == 0 else _t("statements_differ", differ=differ, total=len(rows))


def policy_text(facts: dict, low_w_rows: int | None = None) -> str:
    gaps = facts["eu_gap_by_w_prev"]["wellbeing"]
    p_i = facts["p_intention_yield_by_w_prev"]
    thr = facts["tradeoff_threshold"]["by_w_prev"]
    band_low, band_high = PAPER_TRADEOFF_BAND
    tradeoff = _t(
        "policy_tradeoff",
        thr_trend=_t("rises_with" if rising(thr) else "changes_with"),
        thr_low=f"{thr[0]:.3f}",
        bin_low=bin_label(0),
        thr_high=f"{thr[-1]:.3f}",
        bin_high=bin_label(len(BIN_VALUES) - 1),
        thr_min=f"{min(thr):.2f}",
        thr_max=f"{max(thr):.2f}",
        paper_band_low=f"{band_low:g}",
        paper_band_high=f"{band_high:g}",
        band_clause=_t(
            "below_band_top" if max(thr) < band_high else "reaches_band_top", paper_band_high=f"{band_high:g}"
        ),
    )
    if facts["by_w_prev"]["wellbeing"][0] == "yield":
        return _t(
            "policy_text_yield",
            lead=_t("one_clear_difference" if _differing(facts) == 1 else "a_difference"),
            paper_low_w=f"{PAPER_LOW_WELLBEING_UNYIELD:g}",
            margin_place=_t("margin_smallest_lowest" if gaps[0] == min(gaps) else "margin_lowest"),
            gap_low=f"{gaps[0]:+.3f}",
            gap_high=f"{gaps[-1]:+.3f}",
            direction=_t("same_direction" if gaps[0] < gaps[-1] else "other_direction"),
            p_yield_low=f"{p_i[0]:.2f}",
            low_w_rows="" if low_w_rows is None else _t("low_w_rows", rows=low_w_rows),
            tradeoff=tradeoff,
        )
    return _t("policy_text_reproduced", tradeoff=tradeoff)


def fitted_utility_lines(selected: dict | None) -> list[str]:
    """Where the paper's w[k-1] rule comes from: the four-row decomposition (:mod:`.paper_rule`),
    present when a selected model is reported (its inputs carry the data's event arrays)."""
    d = (selected or {}).get("paper_rule")
    if not d:
        return []
    rows = []
    for r in d["rows"]:
        gaps = ", ".join(f"{g:+.4f}" for g in r["eu_gap"])
        rows.append(f"| {r['row']} | {gaps} | {', '.join(unyield_bins(r['actions'])) or _t('never')} |")
    g = [r["eu_gap"][0] for r in d["rows"]]  # the lowest bin: full, their transitions, their table, hybrid, ours
    if g[1] < 0 and g[2] < 0 and g[4] >= 0:
        verdict = _t(
            "paper_rule_table",
            g_full=f"{g[0]:+.4f}",
            g_transitions=f"{g[1]:+.4f}",
            g_table=f"{g[2]:+.4f}",
            g_hybrid=f"{g[3]:+.4f}",
            g_ours=f"{g[4]:+.4f}",
            share=f"{abs(g[3]) / max(abs(g[2]), 1e-12):.0%}",
            low=d["authors_rows_lowest_bin"],
        )
    else:
        verdict = _t("paper_rule_unattributed", g_full=f"{g[0]:+.4f}", g_hybrid=f"{g[3]:+.4f}", g_ours=f"{g[4]:+.4f}")
    return blocks().lines(
        "fitted_utility",
        bin_range_spaced=_bin_range(" .. "),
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
                    _t(
                        "policy_ip_unyield",
                        model=label,
                        ip=r["previous_intention"],
                        u="w" if r["objective"] == "wellbeing" else "t",
                        gap=f"{r['none']['gap']:+.4f}",
                    )
                )
    return blocks().lines("shipped_policies", table=shipped_policy_table(tables), notes=notes or [_t("policy_ip_none")])


# --- section 7: the selected model ---------------------------------------------------------------------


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


def nested_lines(nested: dict | None, fig: str) -> list[str]:
    """Section 7's headline: the nested selection (:mod:`.nested_selection`) against the baselines."""
    if not nested:
        return []
    m = nested["meta"]
    claims = {(c["target"], c["model"]): c for c in nested["claims"]}
    rows, misses, n_claims = [], [], 0
    for rule in RULES:
        name = nested_name(rule)
        for target, base in CLAIMS:
            c = claims.get((target, name))
            if c is None:
                continue
            opt = claims.get((target, "selected (not nested, optimistic)"))
            mine, ref = nested["models"][name][target], nested["models"][base][target]
            rows.append(
                f"| {target} | {rule} | {mine['log_loss']:.3f} [{mine['ci_low']:.3f}, {mine['ci_high']:.3f}] | {base} "
                f"{ref['log_loss']:.3f} | {c['difference']:+.4f} [{c['ci_low']:+.4f}, {c['ci_high']:+.4f}] | "
                f"{c['better_in_repeats']} of {len(c['per_repeat'])} | {_yes(c['beats_baseline'])} | "
                f"{'-' if opt is None else format(opt['difference'], '+.4f')} |"
            )
            if rule == "best":
                n_claims += 1
                if not c["beats_baseline"]:
                    interval = f"[{c['ci_low']:+.4f}, {c['ci_high']:+.4f}]"
                    misses.append(f"{target} ({c['difference']:+.4f} {interval} nats against {base})")
    spread = "; ".join(f"{key} {s['distinct']}" for key, s in nested["spread"].get("best", {}).items())
    verdict = (
        _t("nested_all_met", n=n_claims)
        if not misses
        else _t("nested_missed", met=n_claims - len(misses), n=n_claims, misses="; ".join(misses))
    )
    return blocks().lines(
        "nested",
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


def selected_section(inp) -> list[str]:
    sel = inp.selected
    if not sel:
        return []
    ev = inp.evaluation
    chosen_rows = [
        f"| {row['cpd']} | {row['label']} | {row['loglik']:.1f} | {row['paper_label']} "
        f"({row['paper_loglik']:.1f}) | {row['gain']:+.1f} |"
        for row in sel["chosen"]
    ]
    candidate_rows = []
    for row in sel["table"]:
        mark = "chosen" if row["chosen"] else ("paper's" if row["paper"] else "")
        crit = " (t[k] marginalised)" if row.get("criterion") == "predictive" else ""
        candidate_rows.append(
            f"| {row['cpd']} | {row['label']} | {row['loglik']:.1f}{crit} [{row['ci_low']:.1f}, "
            f"{row['ci_high']:.1f}] | {row['delta_vs_paper']:+.1f} | {row.get('cpd_loglik', row['loglik']):.1f} "
            f"| {mark} |"
        )
    targets = targets_rows(ev)
    target_rows = [
        f"| {label} | {ref_label} | {'-' if v is None else f'{v:.3f}'} | "
        f"{'-' if r is None else f'{r:.3f}'} | {'-' if met is None else ('yes' if met else '**no**')} |"
        for label, ref_label, v, r, met in targets
    ]
    missed = [t for t in targets if t[4] is False]
    curve: list[str] = []
    if missed and sel.get("learning_curve"):
        folds = int(sel["curve_folds"])
        curve = blocks().lines(
            "learning_curve",
            train_share=f"{folds - 1}/{folds}",
            curve_repeats=sel["curve_repeats"],
            table=learning_curve_table(sel["learning_curve"]),
            gaps=learning_curve_gaps(sel["learning_curve"]),
        )
    pa, sa = curve_ends(inp.curves), curve_ends(sel["curves"])
    curve_rows = [f"| {key} | {pa[key]['w']} | {sa[key]['w']} | {pa[key]['t']} | {sa[key]['t']} |" for key in pa]
    paired = []
    for rp, rs in zip(policy_rows(inp.facts)[2:], policy_rows(sel["facts"])[2:]):
        cp, cs = cells(rp), cells(rs)
        paired.append(f"| {cp[0]} (paper: {cp[1]}) | {cp[2]} | {cs[2]} |")
    meta = sel["selection_meta"]
    return blocks().lines(
        "selected",
        model_label=sel["model_label"],
        model_command=sel["model_command"],
        sel_folds=meta["folds"],
        sel_repeats=meta["repeats"],
        sel_seed=meta["seed"],
        seed=ev["meta"]["seed"],
        chosen_rows=chosen_rows,
        total_gain=f"{sum(r['gain'] for r in sel['chosen']):+.1f}",
        n_candidates=len(sel["table"]),
        fig=inp.figures_rel,
        selection_json=SELECTION_JSON,
        candidate_rows=candidate_rows,
        target_rows=target_rows,
        targets_met=len(targets) - len(missed),
        targets=len(targets),
        learning_curve=curve,
        fig5=sel["fig5"],
        fig6=sel["fig6"],
        fig5_csv=sel["fig5"].replace(".png", ".csv"),
        fig6_csv=sel["fig6"].replace(".png", ".csv"),
        curve_events=last_event(sel["curves"]),
        curve_rows=curve_rows,
        policy_rows=paired,
        policy_verdict=policy_verdict(sel["facts"]),
        shipped_policies=shipped_policy_lines(sel),
        nested=nested_lines(inp.nested, inp.figures_rel),
        optimism=_t("selection_optimism_nested" if inp.nested else "selection_optimism_plain"),
    )


# --- the whole report ----------------------------------------------------------------------------------


def model_prior(model: WBTModel) -> str:
    prior = model.metadata.get("prior")
    return json.dumps(prior) if prior else "not recorded"


def render(inp, extra_sections: list[str] | None = None) -> str:
    """The report's markdown (without the off-policy section, which :mod:`.report` appends)."""
    ev = inp.evaluation
    meta = ev["meta"]
    pp, ll, one = ev["paper_protocol"], ev["loglik"], ev["one_step"]
    c = inp.counts
    w_ok, o_ok = fig5_directions(inp.curves)
    values = {
        "command": inp.command,
        "data_sha256": inp.data_sha256,
        "riders": c["riders"],
        "events": c["events"],
        "rides": c["rides"],
        "paper_rides_note": paper_rides_note(c["rides"]),
        "model_label": inp.model_label,
        "fingerprint": inp.model.fingerprint()[:16],
        "model_prior": model_prior(inp.model),
        "folds": meta["folds"],
        "repeats": meta["repeats"],
        "seed": meta["seed"],
        "prior": meta["prior_description"],
        "fig": inp.figures_rel,
        "evaluation_json": EVALUATION_JSON,
        "stats_rows": stats_rows(inp.stats, c["rides"]),
        "winner_summary": winner_summary(ll),
        "paper_loglik_r": f"{PAPER_LOGLIK['r_dbn']:.2f}",
        "paper_loglik_o": f"{PAPER_LOGLIK['o_dbn']:.2f}",
        "majority_share": f"{100 * majority_share(ev):.1f} %",
        "auc_per_fold": auc_per_fold(one),
        "fig5_w": _yes(w_ok),
        "fig5_wo": _yes(o_ok),
        "policy_verdict": policy_verdict(inp.facts),
        "protocol_rows": protocol_rows(ev, inp.protocol_ceiling),
        "fold_rows": c["r_transitions"] // max(1, meta["folds"]),
        "r_transitions": c["r_transitions"],
        "intention_text": intention_text(ev, c),
        "scored_wt": c["scored_wt"],
        "scored_i": c["scored_i"],
        "selected_label": SELECTED_LABEL,
        "numbers_say": numbers_say(ev),
        "loglik_table": loglik_table(ll),
        "winner_r": ll["winner"]["r_dbn"],
        "winner_o": ll["winner"]["o_dbn"],
        "winner_text": winner_text(ll, c),
        "curve_events": last_event(inp.curves),
        "fig5": FIG5,
        "fig5_csv": FIG5.replace(".png", ".csv"),
        "curve_summary": curve_summary(inp.curves),
        "curve_text": curve_text(inp.curves),
        "fig6": FIG6,
        "fig6_csv": FIG6.replace(".png", ".csv"),
        "policy_rows": policy_rows(inp.facts),
        "policy_text": policy_text(inp.facts, inp.low_w_rows),
        "fitted_utility": fitted_utility_lines(inp.selected),
        "stats_gap": stats_gap(inp.stats),
        "selected_section": selected_section(inp),
        "extra_sections": extra_sections or [],
    }
    for k in ("wellbeing", "trust", "intention"):
        values[f"paper_acc_{k}"] = pct0(PAPER_ACCURACY[k])
        values[f"protocol_{k}"] = ci(pp[k], pct=True)
        values[f"one_step_acc_{k}"] = f"{100 * one[k]['accuracy']['mean']:.1f} %"
    for target in ("wellbeing", "trust", "intention"):
        values[f"metric_table_{target}"] = metric_table(ev, target)
    return blocks().text("report", **values)
