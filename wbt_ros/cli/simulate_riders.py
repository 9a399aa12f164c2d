"""``wbt simulate --riders N --curves F.png``: personalisation learning curves (riders who differ).

Kept apart from ``simulate_cmd`` (two small hooks there: the arguments and one branch in
``run``); the simulation is :mod:`wbt_ros.simulation.personalisation_curves`.
"""

from __future__ import annotations

import argparse
import sys

from . import CLIError


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("riders who differ (per-rider personalisation; docs/riders.md)")
    g.add_argument("--riders", type=int, default=0, help="simulate this many riders of --rider-trips trips (0: off)")
    g.add_argument("--rider-trips", type=int, default=50, help="trips per rider (default 50)")
    g.add_argument(
        "--rider-concentration",
        type=float,
        default=1.0,
        help="riders' spread: Dirichlet concentration around the model (default 1.0: the "
        "strength personalisation chose on the study, assumed as the riders' spread)",
    )
    g.add_argument(
        "--rider-strength",
        type=float,
        default=1.0,
        help="personalisation strength s (default 1.0, chosen on the study)",
    )
    g.add_argument(
        "--rider-p-intention", type=float, default=0.5, help="P(the rider states the intention) (default 0.5)"
    )
    g.add_argument("--curves", metavar="F.png", help="with --riders: the learning curves, PNG + CSV")


def run(args) -> int:
    # imported on use: keeps numpy out of `wbt --help`
    from ..model import load_model
    from ..riders.posterior import check_strength
    from ..simulation.personalisation_curves import learning_curves
    from ..simulation.personalisation_figure import curves_figure

    if not 2 <= args.riders <= 100_000 or not 1 <= args.rider_trips <= 1000:
        raise CLIError("--riders must be in [2, 100000] and --rider-trips in [1, 1000]")
    if not (0 < args.rider_concentration < float("inf")):
        raise CLIError(f"--rider-concentration must be a finite number > 0, got {args.rider_concentration}")
    try:
        check_strength(args.rider_strength)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    for name in ("rider_p_intention", "report_probability"):
        if not 0.0 <= getattr(args, name) <= 1.0:
            raise CLIError(f"--{name.replace('_', '-')} must be a probability in [0, 1]")
    if not args.curves:
        raise CLIError("--riders needs --curves F.png")
    model = load_model(args.model)
    if model.uses_previous_intention:
        raise CLIError(f"{args.model}: --riders supports the paper's model structure only (no ip[k] yet)")

    def progress(done: int, total: int) -> None:
        if not args.quiet and (done % max(1, total // 10) == 0 or done == total):
            print(f"rider {done}/{total}", file=sys.stderr, flush=True)

    rows = learning_curves(
        model,
        args.riders,
        args.rider_trips,
        args.events,
        args.rider_concentration,
        args.rider_strength,
        args.seed,
        progress,
        p_intention=args.rider_p_intention,
        p_report=args.report_probability,
        objective=args.objective,
        yield_cost=args.yield_cost,
    )
    title = (
        f"{args.riders} simulated riders (concentration {args.rider_concentration:g}), {args.events} events a trip, "
        f"P(intention stated) {args.rider_p_intention:g}, P(report) {args.report_probability:g}, strength "
        f"{args.rider_strength:g}, objective {args.objective}; 95 % intervals over riders"
    )
    png, csv_path = curves_figure(rows, args.curves, title, args.force)
    for r in (rows[0], rows[min(9, len(rows) - 1)], rows[-1]):
        print(
            f"trip {r['trip']:3d}: log-loss population {r['loss_population_mean']:.4f}, personalised "
            f"{r['loss_personalised_mean']:.4f}, oracle {r['loss_oracle_mean']:.4f}; regret population "
            f"{r['regret_population_mean']:.5f}, personalised {r['regret_personalised_mean']:.5f}"
        )
    print(f"wrote {png} and {csv_path}")
    return 0
