"""The paper's Figs. 5 and 6 from a model file, each with the CSV of the numbers it plots.

* :func:`inference_curves` / :func:`plot_inference` (Fig. 5): expected w, t and wO (on [0, 1])
  over consecutive scooter events from the model's prior, for the four settings scooter
  action yield/unyield x aligned/not aligned with the rider's intention
  (:func:`wbt_ros.engine.scooter_curve`).
* :func:`policy_table` / :func:`plot_policy` (Fig. 6): the trade-off objective's optimal
  action (U = w + wO - C when yielding) over the yielding cost C in [0, 1], with no evidence
  and for each known w[k-1] bin (:func:`wbt_ros.engine.policy_cost_sweep`).

matplotlib runs with the Agg backend (no display).  PNG and CSV are written atomically (temp
file + rename) and an existing output is refused unless ``force``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...engine import (
    CompiledModel,
    expected_utilities,
    policy_by_bin,
    policy_by_intention,
    policy_cost_sweep,
    prior,
    recommend,
    scooter_curve,
)
from ...engine.belief import condition_on_bin
from ...figure_files import check_outputs, finish_figure, pyplot
from ...model.definition import ACTION_STATES, BIN_VALUES, N_BINS
from ...model.model_file import WBTModel

SETTINGS = ((1, True), (1, False), (0, True), (0, False))  # (action, aligned)
DEFAULT_COSTS = np.round(np.linspace(0.0, 1.0, 101), 10)


def setting_label(action: int, aligned: bool) -> str:
    return f"{ACTION_STATES[action]}, {'aligned' if aligned else 'not aligned'}"


def inference_curves(model: WBTModel, n_events: int = 10) -> list[dict]:
    """Rows ``{action, aligned, event, w, t, wO}``; event 0 is the prior."""
    cm = CompiledModel.from_model(model)
    rows = []
    for action, aligned in SETTINGS:
        curve = scooter_curve(cm, action, aligned, n_events)
        for k in range(n_events + 1):
            rows.append(
                {
                    "action": ACTION_STATES[action],
                    "aligned": int(aligned),
                    "event": int(curve["event"][k]),
                    "w": float(curve["w"][k]),
                    "t": float(curve["t"][k]),
                    "wO": float(curve["wO"][k]),
                }
            )
    return rows


def policy_table(model: WBTModel, costs=DEFAULT_COSTS) -> list[dict]:
    """Rows ``{cost, evidence, w_prev, action}``: evidence ``none`` or ``w[k-1]`` (bin value)."""
    cm = CompiledModel.from_model(model)
    sweep = policy_cost_sweep(cm, prior(cm), costs)
    rows = []
    for n, c in enumerate(sweep["costs"]):
        rows.append(
            {"cost": float(c), "evidence": "none", "w_prev": "", "action": ACTION_STATES[int(sweep["none"][n])]}
        )
        for b in range(N_BINS):
            a = int(sweep["by_w_bin"][n, b])
            rows.append(
                {
                    "cost": float(c),
                    "evidence": "w[k-1]",
                    "w_prev": f"{BIN_VALUES[b]:.1f}",
                    "action": ACTION_STATES[a] if a >= 0 else "impossible",
                }
            )
    return rows


STYLE = {
    (1, True): ("tab:green", "-"),
    (1, False): ("tab:green", "--"),
    (0, True): ("tab:red", "-"),
    (0, False): ("tab:red", "--"),
}


def plot_inference(
    model: WBTModel, out_png, n_events: int = 10, force: bool = False, title: str | None = None
) -> tuple[Path, Path]:
    """Fig. 5: three panels (w, t, wO), four settings each; returns (png, csv)."""
    png, csv_path = check_outputs(out_png, force)
    rows = inference_curves(model, n_events)
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharex=True)
    for ax, (key, label) in zip(
        axes, (("w", "rider's well-being E[w]"), ("t", "trust E[t]"), ("wO", "other's well-being E[wO]"))
    ):
        for action, aligned in SETTINGS:
            sel = [r for r in rows if r["action"] == ACTION_STATES[action] and r["aligned"] == int(aligned)]
            colour, line = STYLE[(action, aligned)]
            ax.plot(
                [r["event"] for r in sel],
                [r[key] for r in sel],
                line,
                color=colour,
                marker="o",
                markersize=3,
                label=f"scooter {setting_label(action, aligned)}",
            )
        ax.set_title(label)
        ax.set_xlabel("scooter event")
        ax.set_ylim(0.0, 1.0)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("expected value on [0, 1]")
    axes[2].legend(fontsize=7, loc="lower left")
    fig.suptitle(title or "Inferred states over consecutive scooter events (cf. paper Fig. 5)", fontsize=10)
    return finish_figure(fig, png, csv_path, rows)


def plot_policy(
    model: WBTModel, out_png, costs=DEFAULT_COSTS, force: bool = False, title: str | None = None
) -> tuple[Path, Path]:
    """Fig. 6: optimal action over the yielding cost C, with no evidence and per w[k-1] bin."""
    png, csv_path = check_outputs(out_png, force)
    rows = policy_table(model, costs)
    costs = np.asarray(costs, dtype=float)
    grid = np.zeros((N_BINS + 1, len(costs)))
    for n, c in enumerate(costs):
        at = [r for r in rows if r["cost"] == float(c)]
        grid[0, n] = 1.0 if at[0]["action"] == "yield" else 0.0
        for b in range(N_BINS):
            grid[b + 1, n] = 1.0 if at[b + 1]["action"] == "yield" else 0.0
    plt = pyplot()
    from matplotlib.colors import ListedColormap  # local: matplotlib only when drawing (see figure_files.pyplot)

    fig, ax = plt.subplots(figsize=(7, 3.6))
    step = costs[1] - costs[0] if len(costs) > 1 else 1.0
    ax.imshow(
        grid,
        aspect="auto",
        origin="lower",
        cmap=ListedColormap(["tab:red", "tab:green"]),
        vmin=0,
        vmax=1,
        extent=(costs[0] - step / 2, costs[-1] + step / 2, -0.5, N_BINS + 0.5),
        interpolation="nearest",
    )
    ax.set_yticks(range(N_BINS + 1))
    ax.set_yticklabels(["no evidence"] + [f"w[k-1] = {v:.1f}" for v in BIN_VALUES])
    ax.set_xlabel("yielding cost C (U = w + wO - C when yielding)")
    from matplotlib.patches import Patch  # local: matplotlib only when drawing (see figure_files.pyplot)

    ax.legend(
        handles=[Patch(color="tab:green", label="yield"), Patch(color="tab:red", label="unyield")],
        fontsize=8,
        loc="upper right",
        framealpha=0.9,
    )
    ax.set_title(title or "Optimal scooter action by cost and known w[k-1] (cf. paper Fig. 6)", fontsize=10)
    return finish_figure(fig, png, csv_path, rows)


def policy_facts(model: WBTModel, costs=DEFAULT_COSTS) -> dict:
    """The policy statements the paper makes, evaluated on ``model`` (for the report)."""
    cm = CompiledModel.from_model(model)
    b = prior(cm)
    facts = {
        "no_evidence": {obj: ACTION_STATES[recommend(cm, b, obj).action] for obj in ("wellbeing", "trust")},
        "by_intention": {
            obj: {ACTION_STATES[i]: ACTION_STATES[a] for i, a in policy_by_intention(cm, b, obj).items()}
            for obj in ("wellbeing", "trust")
        },
        "by_w_prev": {
            obj: [ACTION_STATES[a] if a >= 0 else "impossible" for a in policy_by_bin(cm, b, "w", obj)]
            for obj in ("wellbeing", "trust")
        },
        "by_t_prev": {
            obj: [ACTION_STATES[a] if a >= 0 else "impossible" for a in policy_by_bin(cm, b, "t", obj)]
            for obj in ("wellbeing", "trust")
        },
    }
    facts["eu_gap_by_w_prev"] = {  # EU(yield) - EU(unyield) knowing w[k-1] (positive: yield)
        obj: [float(np.diff(expected_utilities(cm, condition_on_bin(b, "w", x), obj))[0]) for x in range(N_BINS)]
        for obj in ("wellbeing", "trust")
    }
    facts["eu_gap_no_evidence"] = {
        obj: float(np.diff(expected_utilities(cm, b, obj))[0]) for obj in ("wellbeing", "trust")
    }
    facts["p_intention_yield_by_w_prev"] = [float(v) for v in cm.p_intention[1]]
    # exact trade-off thresholds: yielding pays while C < EU(yield | C = 0) - EU(unyield)
    facts["tradeoff_threshold"] = {
        "none": float(np.diff(expected_utilities(cm, b, "tradeoff", 0.0))[0]),
        "by_w_prev": [
            float(np.diff(expected_utilities(cm, condition_on_bin(b, "w", x), "tradeoff", 0.0))[0])
            for x in range(N_BINS)
        ],
    }
    sweep = policy_cost_sweep(cm, b, costs)
    none = sweep["none"]
    flips = [float(costs[n]) for n in range(1, len(costs)) if none[n] != none[n - 1]]
    facts["tradeoff"] = {
        "no_evidence_at_zero_cost": ACTION_STATES[int(none[0])],
        "no_evidence_switch_costs": flips,
        "by_w_prev_switch_costs": [
            [float(costs[n]) for n in range(1, len(costs)) if sweep["by_w_bin"][n, k] != sweep["by_w_bin"][n - 1, k]]
            for k in range(N_BINS)
        ],
    }
    return facts
