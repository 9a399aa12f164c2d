"""Refit ``params/selected_model.yaml`` with today's solver and say how far the committed file is.

Why: the committed second model was fitted by an earlier solver; it is only re-shipped when the
selection changes (docs/fitting.md).  This prints what a refit would change, without writing it:

* ``--select``: the selection (5 x 20 folds, seed 1, ``wbt select``'s settings) over today's
  candidate space without the ``logit`` / ``logit_pooled`` families (the space the committed file
  was chosen from) and whether it picks the committed file's candidates (4.5 CPU s, 2026-12-25);
* always: the committed file's own candidates refitted on all riders (``cpd_selection.fit_chosen``,
  the final fit of ``wbt select``, written and read back as it would ship), the largest absolute
  difference of each rider CPD's table from the committed one (probabilities), both fingerprints.

    WBT_STUDY_DATA=/path/to/study2023 .venv/bin/python benchmarks/refit_selected.py [--select]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _without_logit(spec):
    from wbt_ros.fitting.estimators import families as FAM

    return FAM.candidates_for(spec)


def selection_rows(ev, committed: dict) -> dict:
    """The selection over the space without ``logit`` families against the committed choices."""
    from threadpoolctl import threadpool_limits

    from wbt_ros.fitting.selection import cpd_selection as SEL

    with threadpool_limits(limits=1):
        sel = SEL.select(ev, 5, 20, 1, _without_logit)
    chosen = SEL.choices_of(sel)
    differ = {
        k: {"committed": committed[k].label(), "selected": c.label()} for k, c in chosen.items() if c != committed[k]
    }
    return {"candidates": sum(len(c.scores) for c in sel["cpds"]), "same_as_committed": not differ, "differ": differ}


def _as_written(model):
    """The model as ``wbt select`` would ship it: written to a YAML file and read back."""
    import tempfile

    from wbt_ros.model import load_model
    from wbt_ros.model.model_file import save_model

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "refit.yaml"
        save_model(model, path)
        return load_model(path)


def refit_rows(ev, committed_model, wo_model) -> dict:
    """The committed candidates refitted today, table by table against the committed file."""
    from wbt_ros.fitting.selection import cpd_selection as SEL

    choices = SEL.choices_from_model(committed_model)
    refit = _as_written(SEL.fit_chosen(ev, choices, wo_model))
    diffs = {}
    for section, _, spec in SEL.TARGETS:
        a, b = committed_model.table(section, spec.variable), refit.table(section, spec.variable)
        diffs[f"{section}/{spec.variable}"] = float(abs(a - b).max())
    return {
        "max_table_difference": diffs,
        "committed_fingerprint": committed_model.fingerprint(),
        "refit_fingerprint": refit.fingerprint(),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=os.environ.get("WBT_STUDY_DATA"), help="study folder (or $WBT_STUDY_DATA)")
    p.add_argument("--model", default=str(ROOT / "params" / "selected_model.yaml"), help="the committed model")
    p.add_argument("--wo-model", default=str(ROOT / "params" / "default_model.yaml"), help="its wO tables' source")
    p.add_argument("--select", action="store_true", help="also rerun the selection without the logit families")
    p.add_argument("--json", help="also write the results here")
    args = p.parse_args(argv)
    if not args.data:
        p.error("the study data is needed: --data PATH or $WBT_STUDY_DATA")
    from wbt_ros.fitting.data.event_arrays import EventArrays
    from wbt_ros.fitting.data.study_data import load_events
    from wbt_ros.fitting.selection import cpd_selection as SEL
    from wbt_ros.model import load_model

    ev = EventArrays.from_log(load_events(args.data))
    committed = load_model(args.model)
    t0, load_before = time.process_time(), os.getloadavg()
    out = refit_rows(ev, committed, load_model(args.wo_model))
    if args.select:
        out["selection_without_logit"] = selection_rows(ev, SEL.choices_from_model(committed))
    out["cpu_seconds"] = round(time.process_time() - t0, 1)
    out["load"] = [round(x, 2) for x in load_before]
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
