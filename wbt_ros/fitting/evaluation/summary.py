"""The evaluation result as text: what ``wbt evaluate`` prints, and the rows the report tabulates."""

from __future__ import annotations

from ..crossval.predictions import SETTINGS, TARGETS


def _fmt(entry: dict, digits: int = 3) -> str:
    return f"{entry['mean']:.{digits}f} [{entry['ci_low']:.{digits}f}, {entry['ci_high']:.{digits}f}]"


BIN_METRICS = ("accuracy", "within_one", "mae", "log_loss")
SELECTED_LABEL = "model (selected)"


INTENTION_METRICS = ("accuracy", "log_loss", "auc")


def metric_rows(result: dict) -> list[tuple[str, str, str, dict]]:
    """(method, setting, target, metrics) for the model and every baseline."""
    rows = []
    for setting in SETTINGS:
        for target in TARGETS:
            if target in result[setting]:
                rows.append(("model (DBN)", setting, target, result[setting][target]))
    for setting in SETTINGS:
        for target in TARGETS:
            if target in result.get("selected", {}).get(setting, {}):
                rows.append((SELECTED_LABEL, setting, target, result["selected"][setting][target]))
    for name, by_setting in result.get("baselines", {}).items():
        for setting, by_target in by_setting.items():
            for target, metrics in by_target.items():
                rows.append((name, setting, target, metrics))
    return rows


def format_summary(result: dict) -> str:
    """The human-readable report of :func:`evaluate` (what ``wbt evaluate`` prints)."""
    meta = result["meta"]
    lines = [
        f"data: {meta['data']}  sha256 {str(meta['data_sha256'])[:16]}...  "
        f"{meta['participants']} participants, {meta['events']} events",
        f"{meta['folds']}-fold CV grouped by participant x {meta['repeats']} repeats, seed {meta['seed']}, "
        f"prior {meta['prior_description']}; mean [2.5%, 97.5%] over repeats; {meta['seconds']:.1f} s",
        "",
    ]
    lines.append("1. Paper's protocol (forward samples, no evidence, sorted per column; a distribution match):")
    for k in TARGETS:
        e = result["paper_protocol"][k]
        lines.append(f"   {k:<10} ours {_fmt(e)}   paper {e['paper']:.2f}")
    lines.append("")
    lines.append("2./3. Per-event prediction (model and baselines, same folds and events):")
    header = f"   {'method':<16} {'setting':<9} {'target':<10} " + "  ".join(
        f"{m:<21}" for m in ("accuracy", "within_one / -", "mae / log_loss", "log_loss / auc")
    )
    lines.append(header)
    for method, setting, target, m in metric_rows(result):
        names = BIN_METRICS if target != "intention" else ("accuracy", None, "log_loss", "auc")
        cells = [(_fmt(m[n]) if n else "-") for n in names]
        lines.append(f"   {method:<16} {setting:<9} {target:<10} " + "  ".join(f"{c:<21}" for c in cells))
    lines.append("")
    ll = result["loglik"]
    lines.append("4. Held-out log-likelihood (nats, rider variables, summed over test folds):")
    lines.append(f"   {'r_dbn (paper structure)':<26} {_fmt(ll['r_dbn'], 1)}   paper {ll['r_dbn']['paper']:.2f}")
    lines.append(f"   {'o_dbn (paper structure)':<26} {_fmt(ll['o_dbn'], 1)}   paper {ll['o_dbn']['paper']:.2f}")
    for name, e in ll["alternatives"].items():
        lines.append(f"   {name:<26} {_fmt(e, 1)}   ({e['delta_vs_paper_structure']:+.1f} vs {e['network']})")
    lines.append(f"   best: scooter network {ll['winner']['r_dbn']}, robot network {ll['winner']['o_dbn']}")
    if "selected" in result:
        sel = result["selected"]["loglik"]
        lines.append(
            f"   selected families, all rider CPDs (initial slice from first measurements): {_fmt(sel['total'], 1)}"
        )
    return "\n".join(lines)
