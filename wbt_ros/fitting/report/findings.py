"""What the report concludes, as comparisons of the results (the words are in the template).

Each function answers one question the report's text asks -- does the logistic regression
beat the DBN on every metric, do the Fig. 5 curves move the paper's way, which targets are
met -- so that a conclusion is never written by hand.
"""

from __future__ import annotations

from ...model.definition import BIN_VALUES
from ..evaluation.summary import SELECTED_LABEL, metric_rows
from ..paper.reported import PAPER_LOW_WELLBEING_UNYIELD
from .tables import bin_label, last_event

LOWER_BETTER = ("mae", "log_loss")


#: How close our no-evidence trade-off threshold must be to the paper's cost to count as the same.
TRADEOFF_TOLERANCE = 0.02


def metric(ev: dict, method: str, setting: str, target: str, name: str):
    """Mean of one metric of one method (``dbn``, ``selected`` or a baseline name), or None."""
    label = "model (DBN)" if method == "dbn" else (SELECTED_LABEL if method == "selected" else method)
    for m, st, tg, x in metric_rows(ev):
        if m == label and st == setting and tg == target and name in x:
            return x[name]["mean"]
    return None


def majority_share(ev: dict) -> float:
    try:
        return ev["baselines"]["majority"]["one_step"]["intention"]["accuracy"]["mean"]
    except KeyError:
        return float("nan")


def beats_on_all(ev: dict, a: str, b: str, target: str) -> tuple[bool, list[str]]:
    """Does ``a`` beat ``b`` on every one-step metric of ``target``; the metrics where it does not."""
    worse = []
    for name in ("accuracy", "within_one", "mae", "log_loss"):
        x, y = metric(ev, a, "one_step", target, name), metric(ev, b, "one_step", target, name)
        if x is None or y is None:
            continue
        better = x < y if name in LOWER_BETTER else x > y
        if not better:
            worse.append(name)
    return not worse, worse


def curve_checks(curves: list) -> dict[str, bool]:
    last = last_event(curves)

    def end(action, aligned, key):
        return [r for r in curves if r["action"] == action and r["aligned"] == aligned and r["event"] == last][0][key]

    start = curves[0]
    return {
        "w rises when aligned": all(end(a, 1, "w") > start["w"] for a in ("yield", "unyield")),
        "w falls when not aligned": all(end(a, 0, "w") < start["w"] for a in ("yield", "unyield")),
        "wO rises when the scooter yields": end("yield", 1, "wO") > start["wO"],
        "wO falls when the scooter unyields": end("unyield", 1, "wO") < start["wO"],
    }


def fig5_directions(curves: list) -> tuple[bool, bool]:
    """(w moves with alignment as in the paper, wO moves with the action as in the paper)."""
    checks = curve_checks(curves)
    w_ok = checks["w rises when aligned"] and checks["w falls when not aligned"]
    o_ok = checks["wO rises when the scooter yields"] and checks["wO falls when the scooter unyields"]
    return w_ok, o_ok


def rising(values) -> bool:
    return all(b > a for a, b in zip(values, values[1:]))


def paper_low_w_bins() -> list[str]:
    """The w[k-1] bins in which the paper's rule unyields."""
    return [bin_label(k) for k, v in enumerate(BIN_VALUES) if v <= PAPER_LOW_WELLBEING_UNYIELD]


def unyield_bins(actions) -> list[str]:
    return [bin_label(k) for k, a in enumerate(actions) if a == "unyield"]


def targets_rows(ev: dict) -> list[tuple[str, str, float | None, float | None, bool | None]]:
    """(target, reference, selected value, reference value, met)."""
    out = []

    def add(label, ref_label, sel, ref, lower):
        met = None if sel is None or ref is None else (sel < ref if lower else sel >= ref)
        out.append((label, ref_label, sel, ref, met))

    for target in ("wellbeing", "trust"):
        add(
            f"one-step log-loss, {target}",
            "logistic regression",
            metric(ev, "selected", "one_step", target, "log_loss"),
            metric(ev, "logistic", "one_step", target, "log_loss"),
            True,
        )
    add(
        "one-step log-loss, intention",
        "persistence",
        metric(ev, "selected", "one_step", "intention", "log_loss"),
        metric(ev, "persistence", "one_step", "intention", "log_loss"),
        True,
    )
    for target in ("wellbeing", "trust", "intention"):
        add(
            f"one-step exact-bin accuracy, {target}",
            "persistence (at least)",
            metric(ev, "selected", "one_step", target, "accuracy"),
            metric(ev, "persistence", "one_step", target, "accuracy"),
            False,
        )
    for target in ("wellbeing", "trust", "intention"):
        others = [
            x["log_loss"]["mean"]
            for m, st, tg, x in metric_rows(ev)
            if tg == target and st == "open_loop" and m != SELECTED_LABEL
        ]
        add(
            f"open-loop log-loss, {target}",
            "best other method",
            metric(ev, "selected", "open_loop", target, "log_loss"),
            min(others) if others else None,
            True,
        )
    return out
