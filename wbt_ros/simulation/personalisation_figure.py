"""The simulated personalisation learning curves as a figure (PNG + CSV of every plotted number)."""

from __future__ import annotations

from ..figure_files import check_outputs, finish_figure, pyplot
from .personalisation_curves import MODELS

_COLOURS = {"population": "tab:blue", "personalised": "tab:orange", "oracle": "tab:green"}


def curves_figure(rows: list[dict], png, title: str, force: bool = False):
    """Left: one-step log-loss per trip; right: regret per decision against the oracle."""
    png, csv_path = check_outputs(png, force)
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    trips = [r["trip"] for r in rows]
    for ax, kind, label in zip(
        axes, ("loss", "regret"), ("one-step log-loss of (w, t) (nats)", "regret per decision (utility)")
    ):
        for m in MODELS:
            key = f"{kind}_{m}"
            ax.plot(trips, [r[f"{key}_mean"] for r in rows], color=_COLOURS[m], label=m)
            ax.fill_between(
                trips,
                [r[f"{key}_ci_low"] for r in rows],
                [r[f"{key}_ci_high"] for r in rows],
                color=_COLOURS[m],
                alpha=0.2,
            )
        ax.set_xlabel("trip of the rider")
        ax.set_ylabel(label)
    axes[0].legend()
    fig.suptitle(title, fontsize=9)
    return finish_figure(fig, png, csv_path, rows)
