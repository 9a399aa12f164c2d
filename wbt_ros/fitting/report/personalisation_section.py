"""Section 9 of the report: per-rider personalisation on the study (``wbt personalise study``).

Kept apart from :mod:`.reproduction` (which only appends this section, its figure and its
JSON file); the prose is in the report's template (``templates/reproduction.md``, blocks
``personalisation*``); every number and every "lower/higher/not distinguishable" is computed
here from the results (:mod:`wbt_ros.fitting.personalisation.study`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from ...files import write_atomic
from ..personalisation.fair_baselines import BASELINES
from ..personalisation.study import MODELS, TARGETS, per_rider_scores, summarise
from ..personalisation.study_figure import study_figure
from .files import PERSONALISATION_FIG, PERSONALISATION_JSON
from .prose import blocks as report_blocks

if TYPE_CHECKING:  # annotations only
    import pandas as pd

#: The measurement's settings in the report (those of ``wbt personalise study``'s defaults).
FOLDS, INNER_FOLDS, BOOTSTRAP = 5, 5, 2000
_NAMES = {"w": "well-being", "t": "trust", "i": "the intention"}


def _ci(e: dict, signed: bool = False) -> str:
    f = "+.3f" if signed else ".3f"
    return f"{e['mean']:{f}} [{e['ci_low']:{f}}, {e['ci_high']:{f}}]"


def table_lines(summary: dict) -> list[str]:
    """One row per model: each target's log-loss and accuracy (and, personalised and
    persistence, the paired difference to the population model)."""
    head = "| model | " + " | ".join(f"{t} log-loss | {t} accuracy" for t in TARGETS) + " |"
    lines = [head, "|---" * (1 + 2 * len(TARGETS)) + "|"]
    for model in MODELS:
        cells = []
        for target in TARGETS:
            for metric in ("log_loss", "accuracy"):
                cell = _ci(summary["metrics"][model][target][metric])
                if model != "population":
                    cell += f" ({_ci(summary['difference_vs_population'][model][target][metric], signed=True)})"
                cells.append(cell)
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    return lines


def _verdict(e: dict, lower_is_better: bool) -> str:
    blocks = report_blocks()
    if e["ci_high"] < 0:
        return blocks.text("better" if lower_is_better else "worse")
    if e["ci_low"] > 0:
        return blocks.text("worse" if lower_is_better else "better")
    return blocks.text("no_different")


def findings(summary: dict) -> list[str]:
    """One line per compared model: per target, better / worse / no different by log-loss and
    accuracy (interval excluding zero), with the differences."""
    out = []
    for model in MODELS[1:]:
        parts = []
        for target in TARGETS:
            d = summary["difference_vs_population"][model][target]
            parts.append(
                report_blocks().text(
                    "personalisation_target",
                    target=_NAMES[target],
                    loss=_verdict(d["log_loss"], True),
                    loss_ci=_ci(d["log_loss"], signed=True),
                    accuracy=_verdict(d["accuracy"], False),
                    accuracy_ci=_ci(d["accuracy"], signed=True),
                )
            )
        out.append(report_blocks().text("personalisation_finding", model=model, targets="; ".join(parts)))
    return out


def fair_table(summary: dict) -> list[str]:
    """Personalised (both starts) minus each logistic baseline, per target, log-loss."""
    head = "| personalised | baseline | " + " | ".join(f"{_NAMES[t]}" for t in TARGETS) + " |"
    lines = [head, "|---" * (2 + len(TARGETS)) + "|"]
    for model, per_base in summary["difference_vs_baselines"].items():
        for base in BASELINES:
            cells = [
                f"{_ci(per_base[base][t]['log_loss'], signed=True)} {_verdict(per_base[base][t]['log_loss'], True)}"
                for t in TARGETS
            ]
            lines.append(f"| {model} | {base} | " + " | ".join(cells) + " |")
    return lines


def fair_verdict(summary: dict) -> str:
    """Plainly: does the personalised DBN beat the logistic baselines?  Counted by log-loss."""
    rows = [
        (model, base, t, per_base[base][t]["log_loss"])
        for model, per_base in summary["difference_vs_baselines"].items()
        for base in BASELINES
        for t in TARGETS
    ]
    better = [r for r in rows if r[3]["ci_high"] < 0]
    worse = [r for r in rows if r[3]["ci_low"] > 0]
    if len(better) == len(rows):
        return report_blocks().text("personalisation_fair_wins", wins=", ".join(_NAMES[t] for t in TARGETS))
    worst = max(rows, key=lambda r: r[3]["mean"])
    worst_text = (
        f"the largest gap is {_NAMES[worst[2]]}, {worst[0]} against {worst[1]}: {_ci(worst[3], signed=True)} nats"
    )
    return report_blocks().text(
        "personalisation_fair_loses",
        n=len(rows),
        better=len(better),
        ties=len(rows) - len(better) - len(worse),
        worse=len(worse),
        worst_text=worst_text,
    )


def _sigmas(summary: dict) -> str:
    return "; ".join(
        f"{_NAMES[t]}: " + ", ".join(f"{fold[t]:g}" for fold in summary.get("online_sigma", [])) for t in TARGETS
    )


def _strength(s: float | None) -> str:
    """None (the JSON's inf) and inf as ``inf``."""
    return "inf" if s is None or math.isinf(s) else f"{s:g}"


def _strengths(summary: dict) -> str:
    return "; ".join(f"{setting}: {', '.join(map(_strength, v))}" for setting, v in summary["strengths"].items())


def personalisation_part(df: pd.DataFrame, figures_dir: Path, command: str, rel: str, seed: int) -> str:
    """Run the measurement (``FOLDS`` outer x ``INNER_FOLDS`` inner folds, ``seed``), write
    its figure and JSON into ``figures_dir`` and return the section's markdown."""
    try:
        per_rider = per_rider_scores(df, folds=FOLDS, inner_folds=INNER_FOLDS, seed=seed)
    except ValueError as exc:  # a log without the study's two rides per rider
        return report_blocks().text("personalisation_impossible", error=str(exc)) + "\n"
    summary = summarise(per_rider, bootstrap=BOOTSTRAP, seed=seed)
    summary["meta"] = {"seed": seed, "folds": FOLDS, "inner_folds": INNER_FOLDS, "bootstrap": BOOTSTRAP}
    write_atomic(figures_dir / PERSONALISATION_JSON, json.dumps(summary, indent=1) + "\n")
    study_figure(summary, figures_dir / PERSONALISATION_FIG, force=True)
    text = report_blocks().text(
        "personalisation",
        command=command,
        seed=seed,
        folds=FOLDS,
        inner_folds=INNER_FOLDS,
        bootstrap=BOOTSTRAP,
        level=95,
        riders=summary["riders"],
        json=f"{rel}/{PERSONALISATION_JSON}",
        figure=f"{rel}/{PERSONALISATION_FIG}",
        strengths=_strengths(summary),
        table=table_lines(summary),
        findings=findings(summary),
        sigmas=_sigmas(summary),
        fair_table=fair_table(summary),
        fair_verdict=fair_verdict(summary),
    )
    return text + "\n"
