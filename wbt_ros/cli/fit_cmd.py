"""``wbt fit``: fit every CPD of both DBNs on the study data (or a tidy log) into a model file."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from .. import __version__
from ..files import file_sha256
from . import CLIError
from .common import add_data_argument, data_in_command, load_data
from .dask_option import add_dask_argument

HELP = "fit the model's CPDs (pgmpy BayesianEstimator) and write a model file"
DESCRIPTION = (
    HELP
    + """.

--data is the study folder / main_survey_done.csv or a tidy event log (default:
$WBT_STUDY_DATA). Prior: bdeu with --ess N (default 20, the authors' choice) or dirichlet with
a uniform --alpha A (default 1, paper eq. 8). The model's metadata records the command, the
prior, the data file's name and sha256, participants and transitions, versions and the date.
Refuses to replace OUT unless --force.

--dask: --data is a fleet log (a directory or glob of Parquet/CSV partitions, each trip in
one partition); every partition is counted on a Dask worker, the counts summed and the model
fitted once from them: bit for bit the model a serial fit of the whole log gives.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    add_data_argument(p)
    p.add_argument("--out", required=True, metavar="MODEL.yaml", help="model file to write")
    p.add_argument("--prior", choices=("bdeu", "dirichlet"), default="bdeu", help="parameter prior (default: bdeu)")
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--alpha",
        type=float,
        default=None,
        metavar="A",
        help="uniform Dirichlet pseudo-count per cell (with --prior dirichlet; default 1)",
    )
    group.add_argument(
        "--ess",
        type=float,
        default=None,
        metavar="N",
        help="BDeu equivalent sample size (with --prior bdeu; default 20)",
    )
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")
    add_dask_argument(p)


def canonical_command(args, data) -> str:
    parts = ["--out", str(args.out), "--prior", args.prior]
    if args.alpha is not None:
        parts += ["--alpha", f"{args.alpha:g}"]
    if args.ess is not None:
        parts += ["--ess", f"{args.ess:g}"]
    if args.force:
        parts.append("--force")
    if args.dask is not None:
        parts += ["--dask", args.dask]
    return f"wbt fit --data {data_in_command(args, data)} {shlex.join(parts)}"


def check_options(args, out: Path) -> None:
    """The output may not exist (unless --force); each prior takes its own strength option."""
    if out.exists() and not args.force:
        raise CLIError(f"{out}: exists; pass --force to replace it")
    if args.prior == "bdeu" and args.alpha is not None:
        raise CLIError("--alpha goes with --prior dirichlet (bdeu takes --ess)")
    if args.prior == "dirichlet" and args.ess is not None:
        raise CLIError("--ess goes with --prior bdeu (dirichlet takes --alpha)")
    for name in ("alpha", "ess"):
        value = getattr(args, name)
        if value is not None and not (value > 0 and value < float("inf")):
            raise CLIError(f"--{name} must be a positive number, got {value:g}")


def run(args) -> int:
    # imported on use: keeps numpy, datetime (~2 ms each) out of `wbt --help`
    import datetime
    from importlib.metadata import PackageNotFoundError, version

    from ..model.model_file import save_model

    out = Path(args.out)
    check_options(args, out)
    if args.dask is not None:
        # imported on use: keeps dask ('fleet' extra) out of `wbt --help`
        from .fleet_runs import fleet_fit

        data, model, data_meta, transitions = fleet_fit(args)
    else:
        data, model, data_meta, transitions = _serial_fit(args)
    try:
        pgmpy_version = version("pgmpy")
    except PackageNotFoundError:  # pragma: no cover - pgmpy is in the 'fit' extra with pandas
        pgmpy_version = "unknown"
    model.metadata = {
        "origin": "wbt fit",
        "command": canonical_command(args, data),
        "prior": model.metadata["prior"],
        "estimator": model.metadata["estimator"],
        "data": data_meta,
        "transitions": transitions,
        "assumptions": {
            "first_event": "no transition (previous state not measured); initial slice fitted from each "
            "participant's first measurement",
            "other_wellbeing": "role swap: R-DBN wO[k] | wO[k-1], aR[k]=a from riders' w transitions in robot "
            "events with aO=a; O-DBN wO[k] | wO[k-1] from riders' w transitions in scooter "
            "events; initial wO from the first-measurement w",
            "discretisation": "Likert 1..7 -> 6 bins, right-closed edges 0.999 + i*7.001/6",
        },
        "versions": {"wbt_ros": __version__, "pgmpy": pgmpy_version},
        "date": datetime.datetime.now(datetime.UTC).replace(microsecond=0).isoformat(),
    }
    save_model(model, out, overwrite=args.force)
    t = model.metadata["transitions"]
    print(
        f"wrote {out}: prior {model.metadata['prior']}, {model.metadata['data']['participants']} participants, "
        f"transitions r_dbn {t['r_dbn']}, o_dbn {t['o_dbn']}, wO {t['r_dbn_wO']}/{t['o_dbn_wO']}, "
        f"initial {t['initial']}"
    )
    return 0


def _serial_fit(args):
    """(data path, model, metadata of the data, training-table rows): pgmpy on the whole log."""
    # imported on use: keeps numpy, pandas, pgmpy out of `wbt --help`
    from ..fitting.data.study_data import data_source
    from ..fitting.estimators.fit import fit_model
    from ..fitting.estimators.transitions import transition_counts

    data, events = load_data(args)
    data_file, kind = data_source(data)
    model = fit_model(events, prior=args.prior, alpha=args.alpha, ess=args.ess)
    data_meta = {
        "file": data_file.name,
        "sha256": file_sha256(data_file),
        "format": "tidy event log" if kind == "event_log" else "study (main_survey_done.csv)",
        "participants": int(events["participant"].nunique()),
        "events": int(len(events)),
    }
    return data, model, data_meta, transition_counts(events)
