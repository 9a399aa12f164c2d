"""The paper's significance tests (Welch t-tests, Pearson correlation), recomputed on a tidy log.

Which events each test uses was worked out by matching the paper's degrees of freedom; with
the study's 598 rides every test below lands within ~1.5 df and ~0.1 t of the reported value:

=====================  =========================================================  ===========
test                   rows (tidy log)                                            paper
=====================  =========================================================  ===========
wellbeing_by_robot     w after robot events, yield vs unyield (598 = 290 / 308)    t(594.87) = 7.65
trust_by_scooter       t after scooter events, yield vs unyield                    t(576.114) = 5.54
wellbeing_by_intention w *before* the scooter event (after the ride's robot         t(317.49) = 2.12,
                       event), intention yield vs unyield (419 / 179), one-sided   p = 0.02
                       "yield > unyield"
wellbeing_by_alignment w after scooter events, aligned vs not (304 / 294)          t(577.26) = 7.64
trust_by_alignment     t after scooter events, aligned vs not                      (same sentence)
trust_wellbeing_corr   Pearson r of w and t after scooter events (df = n - 2)      r(597) = 0.7058
=====================  =========================================================  ===========

Notes on the differences: the paper had one more ride (``r(597)`` is ``n - 2`` for 599 rides;
this copy has 598), hence the small shifts in df and t.  The intention test is one-sided: the
paper's ``p = 0.02`` is the one-sided p of ``t = 2.1`` at ~317 df (two-sided would be 0.036);
and it uses the well-being measured *before* the intention was stated, which is also the
model's edge ``w[k-1] -> i[k]`` (the well-being after the scooter event gives t(292) = 0.92).
The paper reports one t for "well-being and trust by alignment"; its df (577.26) matches the
well-being test, so trust by alignment is reported beside it without a paper figure.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import stats as scipy_stats

if TYPE_CHECKING:  # annotations only
    import pandas as pd


@dataclass(frozen=True)
class PaperFigure:
    statistic: float
    df: float
    p: str  # as printed in the paper, e.g. "<0.0001" or "0.02"


@dataclass(frozen=True)
class SignificanceResult:
    name: str
    description: str
    kind: str  # "welch" | "pearson"
    alternative: str  # "two-sided" | "greater"
    n_a: int  # group sizes (yield/aligned first); pearson: n_a = n, n_b = 0
    n_b: int
    mean_a: float
    mean_b: float
    statistic: float  # t or r
    df: float
    p_value: float
    paper: PaperFigure | None

    def as_dict(self) -> dict:
        return asdict(self)


PAPER = {
    "wellbeing_by_robot": PaperFigure(7.65, 594.87, "<0.0001"),
    "trust_by_scooter": PaperFigure(5.54, 576.114, "<0.0001"),
    "wellbeing_by_intention": PaperFigure(2.12, 317.49, "0.02"),
    "wellbeing_by_alignment": PaperFigure(7.64, 577.26, "<0.0001"),
    "trust_by_alignment": None,
    "trust_wellbeing_corr": PaperFigure(0.7058, 597, "<0.0001"),
}


def _welch(name, description, values, groups, alternative="two-sided") -> SignificanceResult:
    values = np.asarray(values, dtype=float)
    groups = np.asarray(groups)
    keep = ~np.isnan(values) & ~np.isnan(groups.astype(float))
    a, b = values[keep & (groups == 1)], values[keep & (groups == 0)]
    if len(a) < 2 or len(b) < 2:
        nan = math.nan
        return SignificanceResult(
            name, description, "welch", alternative, len(a), len(b), nan, nan, nan, nan, nan, PAPER[name]
        )
    res = scipy_stats.ttest_ind(a, b, equal_var=False, alternative=alternative)
    return SignificanceResult(
        name,
        description,
        "welch",
        alternative,
        int(len(a)),
        int(len(b)),
        float(a.mean()),
        float(b.mean()),
        float(res.statistic),
        float(res.df),
        float(res.pvalue),
        PAPER[name],
    )


def paper_tests(df: pd.DataFrame) -> list[SignificanceResult]:
    """The paper's tests on tidy event log ``df`` (1..7 Likert scores, as measured)."""
    df = df.reset_index(drop=True)
    prev_w = df.groupby("participant", sort=False)["wellbeing"].shift(1)
    robot = df[df["contributor"] == "robot"]
    scooter = df[df["contributor"] == "scooter"]
    s_action = scooter["scooter_action"].astype("float64").to_numpy()
    s_intent = scooter["intention"].astype("float64").to_numpy()
    aligned = np.where(np.isnan(s_intent), np.nan, (s_intent == s_action).astype(float))
    out = [
        _welch(
            "wellbeing_by_robot",
            "well-being after robot events: robot yields vs unyields",
            robot["wellbeing"],
            robot["robot_action"].astype("float64"),
        ),
        _welch(
            "trust_by_scooter", "trust after scooter events: scooter yields vs unyields", scooter["trust"], s_action
        ),
        _welch(
            "wellbeing_by_intention",
            "well-being before scooter events (after the previous event): intention yield vs unyield, one-sided",
            prev_w[scooter.index],
            s_intent,
            alternative="greater",
        ),
        _welch(
            "wellbeing_by_alignment",
            "well-being after scooter events: aligned vs not aligned",
            scooter["wellbeing"],
            aligned,
        ),
        _welch("trust_by_alignment", "trust after scooter events: aligned vs not aligned", scooter["trust"], aligned),
    ]
    both = scooter[["wellbeing", "trust"]].dropna()
    if len(both) >= 3:
        r = scipy_stats.pearsonr(both["trust"], both["wellbeing"])
        stat, p = float(r.statistic), float(r.pvalue)
    else:
        stat = p = math.nan
    out.append(
        SignificanceResult(
            "trust_wellbeing_corr",
            "Pearson r of trust and well-being after scooter events",
            "pearson",
            "two-sided",
            int(len(both)),
            0,
            float(both["wellbeing"].mean()),
            float(both["trust"].mean()),
            stat,
            float(len(both) - 2),
            p,
            PAPER["trust_wellbeing_corr"],
        )
    )
    return out


def format_p(p: float) -> str:
    if math.isnan(p):
        return "nan"
    return "<0.0001" if p < 1e-4 else f"{p:.3g}"


def format_table(results: list[SignificanceResult]) -> str:
    """Plain-text table: ours beside the paper's (what ``wbt stats`` prints)."""
    header = f"{'test':<32} {'n (a/b)':>9} {'mean a':>7} {'mean b':>7} {'ours':>22} {'p':>8}   {'paper':>22} {'p':>8}"
    lines = [header, "-" * len(header)]
    for r in results:
        sym = "r" if r.kind == "pearson" else "t"
        ours = f"r({r.df:.0f}) = {r.statistic:.4f}" if r.kind == "pearson" else f"t({r.df:.2f}) = {r.statistic:.3f}"
        n = f"{r.n_a}" if r.kind == "pearson" else f"{r.n_a}/{r.n_b}"
        paper = f"{sym}({r.paper.df:g}) = {r.paper.statistic:g}" if r.paper else "-"
        pp = r.paper.p if r.paper else ""
        name = r.name + (" (1-sided)" if r.alternative == "greater" else "")
        lines.append(
            f"{name:<32} {n:>9} {r.mean_a:7.3f} {r.mean_b:7.3f} {ours:>22} {format_p(r.p_value):>8}   "
            f"{paper:>22} {pp:>8}"
        )
    lines.append("")
    lines.append(
        "a/b: yield/unyield (intention yield/unyield; aligned/not aligned); Pearson means: w, t. "
        "Scores on the 1..7 Likert scale."
    )
    return "\n".join(lines)
