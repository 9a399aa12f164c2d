"""The report's summary and sections 1-4 in words: statistics, intention, baselines, structures, Fig. 5.

Each function returns text (or lines) for one placeholder of the template, its verdict chosen by
comparing the numbers (:mod:`.findings`), never written by hand.
"""

from __future__ import annotations

import numpy as np

from ...model.definition import R_DBN_CPDS
from ..evaluation.summary import metric_rows
from ..paper.reported import PAPER_ACCURACY
from ..paper.stats import PAPER as PAPER_TESTS
from .findings import beats_on_all, fig5_directions, majority_share, metric
from .prose import fill
from .tables import last_event, pct0

#: The paper's Pearson r(df) over rides: df = rides - 2.
_PAPER_CORR = PAPER_TESTS["trust_wellbeing_corr"]
assert _PAPER_CORR is not None  # the paper reports this one (paper/stats.py PAPER)
PAPER_CORR_DF = int(_PAPER_CORR.df)
RIDES_IMPLIED_BY_PAPER = PAPER_CORR_DF + 2
NUMBER_WORDS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine", 10: "ten"}


def stats_gap(stats) -> str:
    with_paper = [r for r in stats if r.paper is not None and r.kind == "welch"]
    if not with_paper:
        return ""
    dt = max(abs(r.statistic - r.paper.statistic) for r in with_paper)
    ddf = max(abs(r.df - r.paper.df) for r in with_paper)
    return fill("stats_gap", dt=f"{dt:.2f}", ddf=f"{ddf:.1f}")


def paper_rides_note(rides: int) -> str:
    if rides == RIDES_IMPLIED_BY_PAPER:
        return fill("rides_as_paper", paper_corr_df=PAPER_CORR_DF)
    return fill("rides_unlike_paper", paper_corr_df=PAPER_CORR_DF, paper_rides=RIDES_IMPLIED_BY_PAPER)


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
            verdict = fill("intention_below_chance")
        elif no_signal:
            shown = in_sample is not None and np.isfinite(in_sample)
            verdict = fill(
                "intention_no_signal", in_sample=fill("intention_in_sample", auc=f"{in_sample:.2f}") if shown else ""
            )
        else:
            verdict = fill("intention_some_signal")
        folds = int(ev["meta"]["folds"])
        per_fold_text = fill(
            "intention_per_fold",
            per_fold_ci=f"{per_fold['mean']:.2f} [{per_fold['ci_low']:.2f}, {per_fold['ci_high']:.2f}]",
            n_fold_models=NUMBER_WORDS.get(folds, str(folds)),
            verdict=verdict,
        )
    return fill(
        "intention",
        accuracy=f"{100 * acc:.1f} %",
        majority=f"{100 * maj:.1f} %",
        comparison=fill("intention_no_better" if acc <= maj + 0.005 else "intention_better"),
        pooled=f"{pooled['mean']:.2f}",
        per_fold=per_fold_text,
        paper_acc=pct0(PAPER_ACCURACY["intention"]),
        split=f"{100 * maj:.0f}/{100 * (1 - maj):.0f}",
    )


def numbers_say(ev: dict) -> list[str]:
    """Section 2's findings, each computed from the tables."""
    lines = []
    for target, name in (("wellbeing", "well-being"), ("trust", "trust")):
        all_better, worse = beats_on_all(ev, "logistic", "dbn", target)
        lr = {m: metric(ev, "logistic", "one_step", target, m) for m in ("log_loss", "accuracy", "mae")}
        db = {m: metric(ev, "dbn", "one_step", target, m) for m in ("log_loss", "accuracy", "mae")}
        if lr["log_loss"] is None:
            continue
        verdict = fill("logistic_beats_all") if all_better else fill("logistic_beats_some", worse=", ".join(worse))
        values = {f"lr_{k}": f"{v:.3f}" for k, v in lr.items()} | {f"dbn_{k}": f"{v:.3f}" for k, v in db.items()}
        lines.append(fill("numbers_logistic", Target=name.capitalize(), verdict=verdict, **values))
    for target, name in (("wellbeing", "well-being"), ("trust", "trust")):
        rows = [(m, x["accuracy"]["mean"]) for m, st, tg, x in metric_rows(ev) if tg == target and st == "one_step"]
        if rows:
            best = max(rows, key=lambda r: r[1])
            lines.append(fill("numbers_best_accuracy", target=name, method=best[0], value=f"{best[1]:.3f}"))
    for target in ("wellbeing", "trust", "intention"):
        rows = [(m, x["log_loss"]["mean"]) for m, st, tg, x in metric_rows(ev) if tg == target and st == "open_loop"]
        if rows:
            best = min(rows, key=lambda r: r[1])
            lines.append(fill("numbers_best_open_loop", target=target, method=best[0], value=f"{best[1]:.3f}"))
    pers = metric(ev, "persistence", "one_step", "intention", "log_loss")
    dbn = metric(ev, "dbn", "one_step", "intention", "log_loss")
    if pers is not None and dbn is not None:
        better = fill("persistence_better" if pers < dbn else "dbn_better")
        lines.append(fill("numbers_intention_persistence", persistence=f"{pers:.3f}", dbn=f"{dbn:.3f}", better=better))
    return lines


NETWORK_LABELS = (("r_dbn", "scooter"), ("o_dbn", "robot"))


def winner_summary(ll: dict) -> str:
    parts = []
    for network, label in NETWORK_LABELS:
        w = ll["winner"][network]
        parts.append(f"{label} network: {fill('winner_summary_paper') if w == network else w}")
    return "; ".join(parts)


def winner_text(ll: dict, counts: dict) -> str:
    parts = []
    beaten = False
    for network, label in NETWORK_LABELS:
        if ll["winner"][network] == network:
            parts.append(fill("winner_paper", network=label))
        else:
            beaten = True
            e = ll["alternatives"][ll["winner"][network]]
            better = [
                n
                for n, a in ll["alternatives"].items()
                if a["network"] == network and a["delta_vs_paper_structure"] > 0
            ]
            parts.append(
                fill(
                    "winner_other",
                    network=label,
                    description=e["description"],
                    delta=f"{e['delta_vs_paper_structure']:+.1f}",
                    better=", ".join(better),
                )
            )
    if beaten:
        parts.append(fill("winner_why", r_transitions=counts["r_transitions"], o_transitions=counts["o_transitions"]))
    return " ".join(parts)


def curve_text(curves: list) -> str:
    w_ok, o_ok = fig5_directions(curves)
    last = last_event(curves)
    ends = {(r["action"], r["aligned"]): r for r in curves if r["event"] == last}
    hi = max(ends, key=lambda k: ends[k]["t"])
    lo = min(ends, key=lambda k: ends[k]["t"])

    def name(k):
        return f"{k[0]} + {'aligned' if k[1] else 'not aligned'}"

    [wo] = [s for s in R_DBN_CPDS if s.variable == "wO[k]"]
    return fill(
        "curve_text",
        w_same=fill("same" if w_ok else "not_so"),
        t_high=name(hi),
        t_high_value=f"{ends[hi]['t']:.3f}",
        t_low=name(lo),
        t_low_value=f"{ends[lo]['t']:.3f}",
        wo_same=fill("same" if o_ok else "not_so"),
        wo_alignment=fill("wo_ignores_alignment") if "al[k]" not in wo.parents else "",
    )
