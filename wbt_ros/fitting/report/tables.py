"""The report's markdown tables and number formats, from the results (no prose: that is in the template)."""

from __future__ import annotations

from ...model.definition import BIN_VALUES
from ..evaluation.summary import metric_rows
from ..paper.reported import PAPER_ACCURACY


def ci(e: dict, digits: int = 3, pct: bool = False) -> str:
    if pct:
        return f"{100 * e['mean']:.1f} % [{100 * e['ci_low']:.1f}, {100 * e['ci_high']:.1f}]"
    return f"{e['mean']:.{digits}f} [{e['ci_low']:.{digits}f}, {e['ci_high']:.{digits}f}]"


def p_text(p: float) -> str:
    return "<0.0001" if p < 1e-4 else f"{p:.4f}"


def pct0(x: float) -> str:
    return f"{100 * x:.0f} %"


def bin_label(k: int) -> str:
    return f"{BIN_VALUES[k]:.1f}"


def stat_text(r) -> str:
    sym = "r" if r.kind == "pearson" else "t"
    return f"{sym}({r.df:.2f}) = {r.statistic:.3f}" if r.kind != "pearson" else f"r({int(r.df)}) = {r.statistic:.4f}"


def stats_rows(stats, rides: int) -> list[str]:
    rows = []
    for r in stats:
        if r.paper is None:
            continue
        sym = "r" if r.kind == "pearson" else "t"
        rows.append(
            f"| {r.description} | {sym}({r.paper.df:g}) = {r.paper.statistic:g}, p {r.paper.p} | {stat_text(r)}, "
            f"p {p_text(r.p_value)} | {rides} rides |"
        )
    return rows


def protocol_rows(ev: dict, ceiling: dict) -> list[str]:
    pp, one, base = ev["paper_protocol"], ev["one_step"], ev["baselines"]
    rows = []
    for k in ("wellbeing", "trust", "intention"):
        maj = base.get("majority", {}).get("one_step", {}).get(k, {}).get("accuracy")
        rows.append(
            f"| {k} | {pct0(PAPER_ACCURACY[k])} | {ci(pp[k], pct=True)} | {100 * ceiling[k]:.1f} % | "
            f"{ci(one[k]['accuracy'], pct=True)} | {'-' if maj is None else ci(maj, pct=True)} |"
        )
    return rows


def metric_table(evaluation: dict, target: str) -> list[str]:
    if target == "intention":
        names = (
            ("accuracy", "accuracy"),
            ("log_loss", "log-loss (nats)"),
            ("auc", "AUC (pooled over folds)"),
            ("auc_per_fold", "AUC (per fold, mean)"),
        )
    else:
        names = (
            ("accuracy", "exact bin"),
            ("within_one", "within one bin"),
            ("mae", "MAE of E[.] on [0, 1]"),
            ("log_loss", "log-loss (nats)"),
        )
    lines = ["| method | setting | " + " | ".join(n for _, n in names) + " |", "|---|---|" + "---|" * len(names)]
    for method, setting, tgt, m in metric_rows(evaluation):
        if tgt != target:
            continue
        bold = "**" if method.startswith("model") else ""
        cells = [f"{bold}{ci(m[k])}{bold}" if k in m else "-" for k, _ in names]
        lines.append(f"| {bold}{method}{bold} | {setting.replace('_', '-')} | " + " | ".join(cells) + " |")
    return lines


def loglik_table(ll: dict) -> list[str]:
    lines = [
        "| structure | network | held-out log-likelihood (nats) | vs the paper's structure | paper |",
        "|---|---|---|---|---|",
    ]
    for name in ("r_dbn", "o_dbn"):
        label = name.replace("_", "-").upper()
        lines.append(f"| **paper's {label}** | {name} | {ci(ll[name], 1)} | - | {ll[name]['paper']:.2f} |")
    for name, e in ll["alternatives"].items():
        lines.append(
            f"| {name}: {e['description']} | {e['network']} | {ci(e, 1)} | {e['delta_vs_paper_structure']:+.1f} | - |"
        )
    return lines


def last_event(curves: list) -> int:
    return max(r["event"] for r in curves)


def _curve_key(action: str, aligned: int) -> str:
    return f"{action}, {'aligned' if aligned else 'not aligned'}"


def curve_ends(curves: list) -> dict:
    """``"yield, aligned"`` -> formatted E[w], E[t], E[wO] ``start -> end`` over the curve."""
    last = last_event(curves)
    out = {}
    for action in ("yield", "unyield"):
        for aligned in (1, 0):
            sel = [r for r in curves if r["action"] == action and r["aligned"] == aligned]
            a, b = sel[0], [r for r in sel if r["event"] == last][0]
            out[_curve_key(action, aligned)] = {k: f"{a[k]:.3f} -> {b[k]:.3f}" for k in ("w", "t", "wO")}
    return out


def curve_summary(curves: list) -> list[str]:
    last = last_event(curves)
    lines = [
        f"| scooter action, alignment | E[w] event 0 -> {last} | E[t] event 0 -> {last} | E[wO] event 0 -> {last} |",
        "|---|---|---|---|",
    ]
    for key, e in curve_ends(curves).items():
        lines.append(f"| {key} | {e['w']} | {e['t']} | {e['wO']} |")
    return lines


def learning_curve_table(rows: list) -> list[str]:
    sizes = sorted({r["riders"] for r in rows})
    keys = [
        ("wellbeing", "log_loss"),
        ("wellbeing", "accuracy"),
        ("trust", "log_loss"),
        ("trust", "accuracy"),
        ("intention", "accuracy"),
    ]
    head = "| riders (train) | " + " | ".join(f"{t} {m}: selected / logistic / persistence" for t, m in keys) + " |"
    out = [head, "|---|" + "---|" * len(keys)]
    for n in sizes:
        cells = []
        for t, m in keys:
            v = {r["method"]: r["mean"] for r in rows if r["riders"] == n and r["target"] == t and r["metric"] == m}
            cells.append(" / ".join(f"{v[k]:.3f}" if k in v else "-" for k in ("selected", "logistic", "persistence")))
        train = [r["train_riders"] for r in rows if r["riders"] == n][0]
        out.append(f"| {n} ({train}) | " + " | ".join(cells) + " |")
    return out


def cells(row: str) -> list[str]:
    return [x.strip() for x in row.strip("|").split("|")]
