"""The study's personalisation figure: each model's one-step score on the second ride minus the
population model's, with rider-bootstrap intervals (PNG + the CSV of the plotted numbers)."""

from __future__ import annotations

from ...figure_files import check_outputs, finish_figure, pyplot
from .study import MODELS, TARGETS

_LABELS = {
    "personalised_observed": "personalised, observed (actions, intentions)",
    "personalised_measured": "personalised, every measurement",
    "personalised_measured_start": "personalised, every measurement, ride started at its measured state",
    "persistence": "per-rider persistence",
    "logistic_population": "population logistic regression",
    "logistic_ride1": "logistic regression with ride-1 covariates",
    "logistic_online": "logistic regression, online per-rider offset",
}
_TARGET_NAMES = {"w": "well-being", "t": "trust", "i": "intention"}


def figure_rows(summary: dict) -> list[dict]:
    rows = []
    for model in MODELS[1:]:
        for target in TARGETS:
            for metric in ("log_loss", "accuracy"):
                d = summary["difference_vs_population"][model][target][metric]
                rows.append({"model": model, "target": target, "metric": metric, **d})
    return rows


def study_figure(summary: dict, png, force: bool = False):
    """Two panels (log-loss, accuracy difference against the population model) per target."""
    png, csv_path = check_outputs(png, force)
    rows = figure_rows(summary)
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, metric, better in zip(axes, ("log_loss", "accuracy"), ("lower", "higher")):
        for j, model in enumerate(MODELS[1:]):
            xs, ys, lo, hi = [], [], [], []
            for k, target in enumerate(TARGETS):
                (row,) = [r for r in rows if r["model"] == model and r["target"] == target and r["metric"] == metric]
                xs.append(k + (j - (len(MODELS) - 2) / 2) * 0.8 / (len(MODELS) - 1))
                ys.append(row["mean"])
                lo.append(row["mean"] - row["ci_low"])
                hi.append(row["ci_high"] - row["mean"])
            ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o", capsize=3, label=_LABELS[model])
        ax.axhline(0.0, color="grey", lw=0.8)
        ax.set_xticks(range(len(TARGETS)), [_TARGET_NAMES[t] for t in TARGETS])
        ax.set_ylabel(f"{metric.replace('_', '-')} minus population's ({better} is better)")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"Second ride, one step ahead, {summary['riders']} riders held out (95 % rider-bootstrap intervals)")
    return finish_figure(fig, png, csv_path, rows)
