"""Section 5 in words: the paper's policy statements against ours, and the authors' fitted utility.

The rows compare what the paper says (yield with no evidence, unyield at low well-being, align
with the stated intention, the trade-off's threshold) with the policy facts of a model
(:func:`wbt_ros.fitting.report.figures.policy_facts`); a verdict is "yes", "no" or "partly".
"""

from __future__ import annotations

from ...model.definition import BIN_VALUES
from ..paper.reported import PAPER_LOW_WELLBEING_UNYIELD, PAPER_TRADEOFF_BAND, PAPER_TRADEOFF_COST
from .findings import TRADEOFF_TOLERANCE, paper_low_w_bins, rising, unyield_bins
from .prose import blocks, fill
from .tables import bin_label


def yes_no(flag: bool) -> str:
    return "yes" if flag else "no"


def bin_range(sep: str = "..") -> str:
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
        "bin_range": bin_range(),
        "ours_low_w": fill("unyield_when", bins=", ".join(low)) if low else fill("always_yield"),
        "gaps_w": ", ".join(f"{g:+.3f}" for g in f["eu_gap_by_w_prev"]["wellbeing"]),
        "same_low_w": yes_no(low == paper_low_w_bins()),
        "ours_t_prev": fill("always_yield") if t_same else ", ".join(f["by_t_prev"]["wellbeing"]),
        "same_t_prev": yes_no(t_same),
        "ours_trust_prev": fill("always_yield") if tw_same else fill("policy_changes"),
        "same_trust_prev": yes_no(tw_same),
        "ours_tradeoff": (
            fill("yield_below_threshold", threshold=f"{threshold:.3f}")
            if single_flip
            else fill("switches_at", flips=str(flips))
        ),
        "same_tradeoff": yes_no(len(flips) == 1 and abs(threshold - PAPER_TRADEOFF_COST) <= TRADEOFF_TOLERANCE),
        "thresholds_by_bin": ", ".join(f"{bin_label(k)}: {c:.3f}" for k, c in enumerate(thr)),
        "same_tradeoff_by_w": _tradeoff_by_w_verdict(thr),
    }
    for obj, u in (("wellbeing", "w"), ("trust", "t")):
        values[f"no_evidence_{u}"] = f["no_evidence"][obj]
        values[f"gap_no_evidence_{u}"] = f"{f['eu_gap_no_evidence'][obj]:+.3f}"
        values[f"same_no_evidence_{u}"] = yes_no(f["no_evidence"][obj] == "yield")
        bi = f["by_intention"][obj]
        values[f"intention_{u}_unyield"], values[f"intention_{u}_yield"] = bi["unyield"], bi["yield"]
        values[f"same_intention_{u}"] = yes_no(bi == {"unyield": "unyield", "yield": "yield"})
    return blocks().lines("policy_rows", **values)


def _tradeoff_by_w_verdict(thr) -> str:
    """The paper: yield up to ~band_low, unyield in the band unless w is very high.  "yes": our
    threshold rises with w[k-1] and spans the band; "partly": some bins' thresholds lie in the
    band; "no": none does."""
    band_low, band_high = PAPER_TRADEOFF_BAND
    if rising(thr) and min(thr) >= band_low - TRADEOFF_TOLERANCE and max(thr) >= band_high:
        return "yes"
    if any(band_low - TRADEOFF_TOLERANCE <= c <= band_high for c in thr):
        return fill("partly")
    return "no"


def _differing(facts: dict) -> int:
    return sum(1 for r in policy_rows(facts)[2:] if r.rstrip(" |").endswith("| no"))


def policy_verdict(facts: dict) -> str:
    rows = policy_rows(facts)[2:]
    differ = _differing(facts)
    return fill("all_reproduced") if differ == 0 else fill("statements_differ", differ=differ, total=len(rows))


def policy_text(facts: dict, low_w_rows: int | None = None) -> str:
    gaps = facts["eu_gap_by_w_prev"]["wellbeing"]
    p_i = facts["p_intention_yield_by_w_prev"]
    thr = facts["tradeoff_threshold"]["by_w_prev"]
    band_low, band_high = PAPER_TRADEOFF_BAND
    tradeoff = fill(
        "policy_tradeoff",
        thr_trend=fill("rises_with" if rising(thr) else "changes_with"),
        thr_low=f"{thr[0]:.3f}",
        bin_low=bin_label(0),
        thr_high=f"{thr[-1]:.3f}",
        bin_high=bin_label(len(BIN_VALUES) - 1),
        thr_min=f"{min(thr):.2f}",
        thr_max=f"{max(thr):.2f}",
        paper_band_low=f"{band_low:g}",
        paper_band_high=f"{band_high:g}",
        band_clause=fill(
            "below_band_top" if max(thr) < band_high else "reaches_band_top", paper_band_high=f"{band_high:g}"
        ),
    )
    if facts["by_w_prev"]["wellbeing"][0] == "yield":
        return fill(
            "policy_text_yield",
            lead=fill("one_clear_difference" if _differing(facts) == 1 else "a_difference"),
            paper_low_w=f"{PAPER_LOW_WELLBEING_UNYIELD:g}",
            margin_place=fill("margin_smallest_lowest" if gaps[0] == min(gaps) else "margin_lowest"),
            gap_low=f"{gaps[0]:+.3f}",
            gap_high=f"{gaps[-1]:+.3f}",
            direction=fill("same_direction" if gaps[0] < gaps[-1] else "other_direction"),
            p_yield_low=f"{p_i[0]:.2f}",
            low_w_rows="" if low_w_rows is None else fill("low_w_rows", rows=low_w_rows),
            tradeoff=tradeoff,
        )
    return fill("policy_text_reproduced", tradeoff=tradeoff)
