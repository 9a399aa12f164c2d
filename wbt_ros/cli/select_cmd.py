"""``wbt select``: choose structure x family x prior per CPD held out, and write that model."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from .. import __version__
from ..paths import DEFAULT_MODEL, REPO_ROOT
from . import CLIError
from .common import add_data_argument, add_processes_argument, data_in_command, load_data

HELP = "choose structure x CPD family x prior by grouped held-out log-likelihood; write the chosen model"
DESCRIPTION = (
    HELP
    + """.

Every CPD of the rider (initial t, w | t; scooter i, t, w; robot t, w) is scored over grouped
cross-validation folds (riders never in both train and test) for every candidate: any subset of
the engine's parents (the intention may also depend on the previous stated intention ip[k]),
families tabular / ordinal / sticky ordinal (and variants), and several priors. The best
candidate of each CPD is refitted on all riders and compiled into the engine's 6-bin tables;
the other road user's wO tables are copied from --wo-model (never measured, nothing to select).
The model file records every CPD's family, parents used, prior and fitted parameters, and the
selection settings; --table writes the whole comparison as JSON.

--nested JSON also runs nested cross-validation: the whole selection (the same --folds x
--repeats inside) repeated on the training riders of every outer fold, the outer test riders
scored one step ahead against logistic regression, persistence and the paper's DBN -- the
honest estimate of how well the selected model predicts new riders (the selection's own scores
are optimistic). It reruns the selection outer-folds x outer-repeats times, in --processes
worker processes (the result does not depend on how many); time: docs/performance.md.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_data_argument(p)
    p.add_argument("--out", required=True, metavar="MODEL.yaml", help="model file to write")
    p.add_argument(
        "--wo-model",
        default=str(DEFAULT_MODEL),
        metavar="MODEL.yaml",
        help="model whose wO tables are copied (default params/default_model.yaml)",
    )
    p.add_argument("--folds", type=int, default=5, help="folds per repeat (default 5)")
    p.add_argument("--repeats", type=int, default=20, help="cross-validation repeats (default 20)")
    p.add_argument(
        "--seed",
        type=int,
        default=1,
        help="random seed of the selection splits (default 1; the evaluation's default is 0)",
    )
    p.add_argument("--table", metavar="JSON", help="also write every candidate's score to this JSON file")
    p.add_argument(
        "--nested",
        metavar="JSON",
        help="also run nested cross-validation (the selection repeated inside every outer fold) and write it as JSON",
    )
    p.add_argument("--outer-folds", type=int, default=5, help="outer folds of --nested (default 5)")
    p.add_argument("--outer-repeats", type=int, default=3, help="outer repeats of --nested (default 3)")
    add_processes_argument(p)
    p.add_argument("--force", action="store_true", help="replace existing outputs")


def run(args) -> int:
    # imported on use: keeps numpy, pandas/pgmpy ('fit' extra), json (~2 ms each) out of `wbt --help`
    import json

    from threadpoolctl import threadpool_limits

    from ..fitting.data.event_arrays import EventArrays
    from ..fitting.data.study_data import data_sha256
    from ..fitting.selection.cpd_selection import choices_of, fit_chosen, select, selection_table
    from ..model import load_model
    from ..model.model_file import save_model, write_atomic

    out = Path(args.out)
    outputs = [out] + [Path(x) for x in (args.table, args.nested) if x]
    for path in outputs:
        if path.exists() and not args.force:
            raise CLIError(f"{path}: exists; pass --force to replace it")
    if args.repeats < 1:
        raise CLIError(f"--repeats must be >= 1, got {args.repeats}")
    wo_model = load_model(args.wo_model)
    data, events = load_data(args)
    ev = EventArrays.from_log(events)
    if not 2 <= args.folds <= ev.n_groups:
        raise CLIError(f"--folds must be between 2 and the number of participants ({ev.n_groups}), got {args.folds}")
    with threadpool_limits(limits=1):
        selection = select(ev, folds=args.folds, repeats=args.repeats, seed=args.seed)
    choices = choices_of(selection)
    model = fit_chosen(ev, choices, wo_model)

    command = _command(args, data, out)
    gains = {
        f"{c.section}/{c.spec.variable}": round(c.scores[0][1] - c.score_of(c.paper), 2) for c in selection["cpds"]
    }
    model.metadata = {
        "origin": "wbt select",
        "command": " ".join(command),
        "selection": {
            **selection["meta"],
            "criterion": "grouped held-out log-likelihood (nats), sum over a repeat's test folds, mean over repeats",
            "gain_vs_paper_cpd_nats": gains,
        },
        "wo_tables_from": _label(args.wo_model),
        "data": {"sha256": data_sha256(data), "participants": ev.n_groups, "events": int(len(ev.group))},
        "versions": {"wbt_ros": __version__},
    }
    save_model(model, out, overwrite=args.force)
    if args.table:
        write_atomic(
            Path(args.table),
            json.dumps({"meta": selection["meta"], "rows": selection_table(selection)}, indent=1) + "\n",
        )
    _print_selection(args, ev.n_groups, selection)
    print(f"wrote {out}" + (f" and {args.table}" if args.table else ""))
    if args.nested:
        _nested(args, events, choices, command)
    return 0


def _nested(args, events, choices, command) -> None:
    """``--nested``: the selection inside every outer fold; the shipped choices as the optimistic row."""
    import json

    from ..fitting.selection.nested import NestedConfig, nested_selection, summary_lines
    from ..model.model_file import write_atomic

    cfg = NestedConfig(
        outer_folds=args.outer_folds,
        outer_repeats=args.outer_repeats,
        inner_folds=args.folds,
        inner_repeats=args.repeats,
        inner_seed=args.seed,
        progress=True,
        processes=args.processes,
    )
    problem = cfg.problem()
    if problem:
        raise CLIError(f"--nested: {problem}")
    res = nested_selection(events, cfg, choices)
    res["meta"]["command"] = " ".join(command + ["--nested", shlex.quote(args.nested)])
    write_atomic(Path(args.nested), json.dumps(res, indent=1) + "\n")
    print("\n".join(summary_lines(res)))
    print(f"wrote {args.nested}")


def _label(path) -> str:
    """A path as the model's metadata records it: relative to the repository when inside it."""
    path = Path(path).resolve()
    try:
        return str(path.relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def _command(args, data, out: Path) -> list[str]:
    """The ``wbt select`` command line that reproduces this model (its metadata's ``command``),
    as shell words already quoted (``--data``: ``common.data_in_command``)."""
    words = ["--out", _label(out), "--folds", str(args.folds), "--repeats", str(args.repeats), "--seed", str(args.seed)]
    if args.table:
        words += ["--table", _label(args.table)]
    return ["wbt", "select", "--data", data_in_command(args, data), *map(shlex.quote, words)]


def _print_selection(args, participants: int, selection: dict) -> None:
    """Each CPD's chosen family with its held-out log-likelihood and its gain over the paper's."""
    print(
        f"selection: {args.folds}-fold x {args.repeats} repeats, seed {args.seed}, "
        f"{participants} participants, {selection['meta']['seconds']:.1f} s"
    )
    for c in selection["cpds"]:
        best, mean = c.scores[0][0], c.scores[0][1]
        print(
            f"  {c.section}/{c.spec.variable:<7} {best.label():<52} {mean:9.1f}  "
            f"({mean - c.score_of(c.paper):+.1f} vs the paper's {c.paper.label()})"
        )
