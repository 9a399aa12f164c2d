"""The prompting Pareto curve of ``wbt simulate --prompt-sweep``: utility per decision against
prompts per trip, one point per cost (PNG + the CSV of every plotted number)."""

from __future__ import annotations

import math
import os
from pathlib import Path

from ..figure_files import check_outputs, finish_figure, pyplot
from .prompting_sweep import pareto_front


def _err(rows, key: str, lo: str, hi: str):
    return [[r[key] - r[lo] for r in rows], [r[hi] - r[key] for r in rows]]


def _exact_gains(rows: list[dict]) -> list[tuple[float, float]]:
    """(exact prompts, exact utility minus never's exact utility) of the rows that have them."""
    never = [r for r in rows if r["policy"] == "never" and not math.isnan(r["exact_utility_per_decision"])]
    if not never:
        return []
    base = never[0]["exact_utility_per_decision"]
    return [
        (r["exact_prompts_per_trip"], r["exact_utility_per_decision"] - base)
        for r in rows
        if not math.isnan(r["exact_utility_per_decision"])
    ]


def plot_prompting(rows: list[dict], out_png: str | os.PathLike, title: str, force: bool = False) -> tuple[Path, Path]:
    """Left: the curve -- utility per decision minus never's (paired over trips, 95 % intervals)
    against prompts per trip, exact values as open circles where computed; right: the same gain
    and the prompts per trip by cost."""
    png, csv_path = check_outputs(out_png, force)
    plt = pyplot()
    fig, (ax, ax_c) = plt.subplots(1, 2, figsize=(11, 4.4))
    _curve(ax, rows)
    _by_cost(ax_c, [r for r in rows if r["policy"] == "voi"])
    fig.suptitle(title, fontsize=9)
    return finish_figure(fig, png, csv_path, rows)


def _curve(ax, rows: list[dict]) -> None:
    """The Pareto curve: paired gain over never against prompts per trip, exact values beside."""
    voi = [r for r in rows if r["policy"] == "voi"]
    ax.errorbar(
        [r["prompts_per_trip"] for r in voi],
        [r["gain_vs_never"] for r in voi],
        xerr=_err(voi, "prompts_per_trip", "prompts_ci_low", "prompts_ci_high"),
        yerr=_err(voi, "gain_vs_never", "gain_ci_low", "gain_ci_high"),
        fmt="o-",
        color="tab:blue",
        markersize=3,
        capsize=2,
        label="ask when VOI > cost c (Monte Carlo)",
    )
    last_x = -1.0
    for r in sorted(voi, key=lambda r: r["prompts_per_trip"]):  # labels at least 0.3 prompts apart
        if r["prompts_per_trip"] - last_x >= 0.3:
            last_x = r["prompts_per_trip"]
            ax.annotate(
                f"c={r['cost']:g}",
                (r["prompts_per_trip"], r["gain_vs_never"]),
                fontsize=6,
                xytext=(4, -9),
                textcoords="offset points",
                color="tab:blue",
            )
    for name, marker in (("never", "s"), ("always", "^")):
        for r in (r for r in rows if r["policy"] == name):
            ax.errorbar(
                [r["prompts_per_trip"]],
                [r["gain_vs_never"]],
                yerr=_err([r], "gain_vs_never", "gain_ci_low", "gain_ci_high"),
                fmt=marker,
                color="black",
                capsize=3,
                label=f"{name} ask",
            )
    exact = _exact_gains(rows)
    if exact:
        ax.plot(*zip(*exact), "o", fillstyle="none", color="tab:red", markersize=8, label="exact (every history)")
    front = pareto_front(rows)
    ax.plot(
        [r["prompts_per_trip"] for r in front],
        [r["gain_vs_never"] for r in front],
        ":",
        color="grey",
        label="Pareto front of the runs",
    )
    never_u = next(r["utility_per_decision"] for r in rows if r["policy"] == "never")
    ax.set_xlabel("prompts per trip")
    ax.set_ylabel(f"utility per decision minus never's ({never_u:.4f})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")


def _by_cost(ax_c, voi: list[dict]) -> None:
    """The gain over never and the prompts per trip against the cost of a question."""
    costs = [r["cost"] for r in voi]
    ax_c.errorbar(
        costs,
        [r["gain_vs_never"] for r in voi],
        yerr=_err(voi, "gain_vs_never", "gain_ci_low", "gain_ci_high"),
        fmt="o-",
        color="tab:blue",
        markersize=3,
        capsize=2,
        label="utility gain over never (paired)",
    )
    ax_c.axhline(0.0, color="grey", lw=0.8)
    ax_c.set_xlabel("cost c of a question (utility units)")
    ax_c.set_ylabel("utility per decision minus never's")
    ax_q = ax_c.twinx()
    ax_q.plot(
        costs, [r["prompts_per_trip"] for r in voi], "s--", color="tab:orange", markersize=3, label="prompts per trip"
    )
    ax_q.set_ylabel("prompts per trip")
    ax_c.grid(alpha=0.3)
    handles = ax_c.get_legend_handles_labels()[0] + ax_q.get_legend_handles_labels()[0]
    ax_c.legend(handles, [h.get_label() for h in handles], fontsize=7, loc="upper right")
