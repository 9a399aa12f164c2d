"""The study's value-of-asking figure: per objective, how often knowing the stated intention changed
the recommendation and what it was worth (PNG + the CSV of the plotted numbers)."""

from __future__ import annotations

from ...figure_files import check_outputs, finish_figure, pyplot

_SERIES = (
    ("realised_value", "realised: EU(informed) - EU(uninformed), under the informed belief"),
    ("expected_value", "expected before the answer: the intention's value of information"),
)


def figure_rows(res: dict) -> list[dict]:
    """One row per (objective, statistic): its mean and rider-bootstrap interval."""
    rows = []
    for r in res["results"]:
        label = r["objective"] + (f" C={r['yield_cost']:g}" if r["objective"] == "tradeoff" else "")
        for stat in ("changed", "realised_value", "expected_value", "changed_value"):
            rows.append({"objective": label, "statistic": stat, **r[stat]})
    return rows


def asking_figure(res: dict, png, title: str, force: bool = False):
    """Left: share of stated decisions whose recommendation changed; right: value per decision."""
    png, csv_path = check_outputs(png, force)
    rows = figure_rows(res)
    labels = list(dict.fromkeys(r["objective"] for r in rows))
    plt = pyplot()
    fig, (ax_c, ax_v) = plt.subplots(1, 2, figsize=(10, 4))

    def draw(ax, stat: str, offset: float, label: str | None) -> None:
        sel = [next(r for r in rows if r["objective"] == o and r["statistic"] == stat) for o in labels]
        ys = [r["mean"] for r in sel]
        err = [[r["mean"] - r["ci_low"] for r in sel], [r["ci_high"] - r["mean"] for r in sel]]
        ax.errorbar([k + offset for k in range(len(labels))], ys, yerr=err, fmt="o", capsize=3, label=label)

    draw(ax_c, "changed", 0.0, None)
    ax_c.set_ylim(0, 1)
    ax_c.set_ylabel("share of stated decisions: recommendation changed")
    for n, (stat, label) in enumerate(_SERIES):
        draw(ax_v, stat, (n - 0.5) * 0.2, label)
    ax_v.set_ylabel("utility per stated decision (objective's units)")
    ax_v.set_ylim(bottom=0)
    ax_v.legend(fontsize=7, loc="lower left")
    for ax in (ax_c, ax_v):
        ax.set_xticks(range(len(labels)), labels)
        ax.set_xlim(-0.5, len(labels) - 0.5)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=9)
    return finish_figure(fig, png, csv_path, rows)
