"""docs/REPRODUCTION.md's text: the results turned into the values of ``templates/reproduction.md``.

The prose lives in the template; this module hands it what it says -- every count from the
data actually read, every verdict ("beats", "the same", "not so", "k of n targets met") from a
comparison of the numbers (:mod:`.findings`), the tables (:mod:`.tables`).
:func:`render` is a pure function of :class:`~.reproduction.ReportInputs`.
"""

from __future__ import annotations

import json

from ...model.model_file import WBTModel
from ..evaluation.summary import SELECTED_LABEL
from ..paper.reported import PAPER_ACCURACY, PAPER_LOGLIK
from .files import EVALUATION_JSON, FIG5, FIG6
from .findings import fig5_directions, majority_share
from .policy_text import policy_rows, policy_text, policy_verdict, yes_no
from .prose import blocks
from .results_text import (
    auc_per_fold,
    curve_text,
    intention_text,
    numbers_say,
    paper_rides_note,
    stats_gap,
    winner_summary,
    winner_text,
)
from .science_text import fitted_utility_lines
from .selected_text import selected_section
from .tables import ci, curve_summary, last_event, loglik_table, metric_table, pct0, protocol_rows, stats_rows


def model_prior(model: WBTModel) -> str:
    prior = model.metadata.get("prior")
    return json.dumps(prior) if prior else "not recorded"


def provenance_values(inp) -> dict:
    """What the report was made from: the command, the data, the model, the evaluation's settings."""
    meta, c = inp.evaluation["meta"], inp.counts
    return {
        "command": inp.command,
        "data_sha256": inp.data_sha256,
        "riders": c["riders"],
        "events": c["events"],
        "rides": c["rides"],
        "paper_rides_note": paper_rides_note(c["rides"]),
        "model_label": inp.model_label,
        "fingerprint": inp.model.fingerprint()[:16],
        "model_prior": model_prior(inp.model),
        "folds": meta["folds"],
        "repeats": meta["repeats"],
        "seed": meta["seed"],
        "prior": meta["prior_description"],
        "fig": inp.figures_rel,
        "evaluation_json": EVALUATION_JSON,
        "fold_rows": c["r_transitions"] // max(1, meta["folds"]),
        "r_transitions": c["r_transitions"],
        "scored_wt": c["scored_wt"],
        "scored_i": c["scored_i"],
        "selected_label": SELECTED_LABEL,
    }


def summary_values(inp) -> dict:
    """The summary table's cells: every figure the paper reports beside ours."""
    ev = inp.evaluation
    pp, ll, one = ev["paper_protocol"], ev["loglik"], ev["one_step"]
    w_ok, o_ok = fig5_directions(inp.curves)
    values = {
        "stats_rows": stats_rows(inp.stats, inp.counts["rides"]),
        "winner_summary": winner_summary(ll),
        "paper_loglik_r": f"{PAPER_LOGLIK['r_dbn']:.2f}",
        "paper_loglik_o": f"{PAPER_LOGLIK['o_dbn']:.2f}",
        "majority_share": f"{100 * majority_share(ev):.1f} %",
        "auc_per_fold": auc_per_fold(one),
        "fig5_w": yes_no(w_ok),
        "fig5_wo": yes_no(o_ok),
        "policy_verdict": policy_verdict(inp.facts),
    }
    for k in ("wellbeing", "trust", "intention"):
        values[f"paper_acc_{k}"] = pct0(PAPER_ACCURACY[k])
        values[f"protocol_{k}"] = ci(pp[k], pct=True)
        values[f"one_step_acc_{k}"] = f"{100 * one[k]['accuracy']['mean']:.1f} %"
    return values


def section_values(inp) -> dict:
    """Sections 1-7: tables, figures and the words computed from them."""
    ev, c = inp.evaluation, inp.counts
    ll = ev["loglik"]
    values = {
        "protocol_rows": protocol_rows(ev, inp.protocol_ceiling),
        "intention_text": intention_text(ev, c),
        "numbers_say": numbers_say(ev),
        "loglik_table": loglik_table(ll),
        "winner_r": ll["winner"]["r_dbn"],
        "winner_o": ll["winner"]["o_dbn"],
        "winner_text": winner_text(ll, c),
        "curve_events": last_event(inp.curves),
        "fig5": FIG5,
        "fig5_csv": FIG5.replace(".png", ".csv"),
        "curve_summary": curve_summary(inp.curves),
        "curve_text": curve_text(inp.curves),
        "fig6": FIG6,
        "fig6_csv": FIG6.replace(".png", ".csv"),
        "policy_rows": policy_rows(inp.facts),
        "policy_text": policy_text(inp.facts, inp.low_w_rows),
        "fitted_utility": fitted_utility_lines(inp.selected),
        "stats_gap": stats_gap(inp.stats),
        "selected_section": selected_section(inp),
    }
    for target in ("wellbeing", "trust", "intention"):
        values[f"metric_table_{target}"] = metric_table(ev, target)
    return values


def render(inp, extra_sections: list[str] | None = None) -> str:
    """The report's markdown (without the off-policy section, which :mod:`.reproduction` appends)."""
    values = provenance_values(inp) | summary_values(inp) | section_values(inp)
    return blocks().text("report", **values, extra_sections=extra_sections or [])
