"""The trade-off curve of ``wbt simulate --sweep``: rider well-being against the other's, by C."""

from __future__ import annotations

import os
from pathlib import Path

from ..figure_files import check_outputs, finish_figure, pyplot


def plot_tradeoff(
    rows: list[dict], out_png: str | os.PathLike, force: bool = False, title: str | None = None
) -> tuple[Path, Path]:
    """Mean w (x) against mean wO (y) over simulated trips, one point per (policy, C)."""
    png, csv_path = check_outputs(out_png, force)
    plt = pyplot()
    fig, (ax_c, ax) = plt.subplots(1, 2, figsize=(11, 4.2))
    swept = [p for p in dict.fromkeys(r["policy"] for r in rows) if p.startswith(("cim-", "lookahead-"))]
    colours = ("tab:blue", "tab:purple")
    for n, name in enumerate(swept):
        sel = [r for r in rows if r["policy"] == name]
        colour = colours[n % 2]
        costs = [r["yield_cost"] for r in sel]
        ax_c.plot(costs, [r["mean_w"] for r in sel], "o-", color=colour, markersize=3, label=f"{name}: rider w")
        ax_c.plot(costs, [r["mean_wo"] for r in sel], "s--", color=colour, markersize=3, label=f"{name}: other wO")
        ax.plot(
            [r["mean_w"] for r in sel],
            [r["mean_wo"] for r in sel],
            "o-",
            color=colour,
            markersize=4,
            label=f"{name} over C",
        )
        seen: dict[tuple[float, float], list[float]] = {}
        for r in sel:  # label each distinct point once, with the range of C that lands there
            key = (round(r["mean_w"], 3), round(r["mean_wo"], 3))
            seen.setdefault(key, []).append(r["yield_cost"])
        for (x, y), cs in seen.items():
            text = f"C={cs[0]:g}" if len(cs) == 1 else f"C={cs[0]:g}..{cs[-1]:g}"
            ax.annotate(text, (x, y), fontsize=7, xytext=(5, -10 if n else 4), textcoords="offset points", color=colour)
    first_cost = rows[0]["yield_cost"]
    for name, marker in (("always-yield", "^"), ("always-unyield", "v"), ("follow-intention", "D")):
        sel = [r for r in rows if r["policy"] == name and r["yield_cost"] == first_cost]
        if sel:
            ax.plot(
                sel[0]["mean_w"],
                sel[0]["mean_wo"],
                marker,
                color="black",
                markersize=6,
                label=name,
                linestyle="none",
                fillstyle="none",
            )
    ax_c.set_xlabel("yield cost C")
    ax_c.set_ylabel("mean over the trip (simulated), on [0, 1]")
    ax_c.grid(alpha=0.3)
    ax_c.legend(fontsize=7, loc="best")
    ax_c.set_title("well-being of rider and other road user by C", fontsize=9)
    ax.set_xlabel("rider's well-being, mean of w over the trip")
    ax.set_ylabel("other road user's well-being, mean of wO")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("trade-off curve (each point: one C)", fontsize=9)
    fig.suptitle(title or "Trade-off objective U = w + wO - C per yield, simulated trips", fontsize=10)
    return finish_figure(fig, png, csv_path, rows)
