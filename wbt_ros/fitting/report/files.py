"""The files ``wbt report`` writes beside docs/REPRODUCTION.md (in its ``figures/`` folder).

Named once here: the report links them, ``make_report`` writes them and refuses to overwrite
them without ``--force``.
"""

from __future__ import annotations

from pathlib import Path

FIG5 = "fig5_inference.png"
FIG6 = "fig6_policy.png"
EVALUATION_JSON = "evaluation.json"
OFF_POLICY_JSON = "off_policy.json"
FIG5_SELECTED = "fig5_inference_selected.png"
FIG6_SELECTED = "fig6_policy_selected.png"
SELECTION_JSON = "selection.json"
PERSONALISATION_FIG = "personalisation_study.png"
PERSONALISATION_JSON = "personalisation_study.json"
NESTED_JSON = "nested_selection.json"
VALUE_OF_ASKING_FIG = "value_of_asking_study.png"
VALUE_OF_ASKING_JSON = "value_of_asking_study.json"


def csv_of(png: str) -> str:
    """The numbers of a figure, written beside its PNG."""
    return png.replace(".png", ".csv")


def outputs(out_md: Path, figures_dir: Path, selected: bool = False, nested: bool = False) -> list[Path]:
    """Every file one report writes (the selected model's only with ``selected``, the nested
    selection's only with ``nested``)."""
    names = [FIG5, csv_of(FIG5), FIG6, csv_of(FIG6), EVALUATION_JSON, OFF_POLICY_JSON]
    names += [PERSONALISATION_FIG, csv_of(PERSONALISATION_FIG), PERSONALISATION_JSON]
    names += [VALUE_OF_ASKING_FIG, csv_of(VALUE_OF_ASKING_FIG), VALUE_OF_ASKING_JSON]
    if selected:
        names += [FIG5_SELECTED, csv_of(FIG5_SELECTED), FIG6_SELECTED, csv_of(FIG6_SELECTED), SELECTION_JSON]
    if selected and nested:
        names.append(NESTED_JSON)
    return [out_md] + [figures_dir / n for n in names]
