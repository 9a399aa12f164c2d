"""``wbt simulate``: what each policy does to riders and other road users over simulated trips."""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import time
from pathlib import Path

from ..paths import REPO_ROOT
from . import CLIError, simulate_prompting, simulate_riders
from .common import add_model_argument
from .dask_option import add_dask_argument
from .report_cmd import _label

HELP = "simulate policies on the fitted model as a generative rider (trip means, yield rate, gap to an oracle)"
DESCRIPTION = (
    HELP
    + """.

The model is the rider: latent w, t and wO drawn from its initial slice and stepped through its
CPDs, intentions drawn from P(i | w[k-1]) (stated before every decision unless --intentions
hidden), optional self-reports (--report-probability, drawn from the report likelihood). The
node's belief is the exact filter on what the node would see. Policies (--policies, default all):
  cim-wellbeing, cim-trust, cim-tradeoff   the node's recommendation under each objective (C = --yield-cost)
  lookahead-hH                             look-ahead over H events (default H = --horizon) under --objective
  always-yield, always-unyield, follow-intention (yield when none stated), random
  oracle                                   knows the true w, t, wO: the myopic best action (always run)
Contributors (--contributors): alternating (robot first, as the study; --first scooter),
random (scooter with probability --p-scooter), log:FILE (a tidy event log or the study folder:
each participant's contributors and robot actions), bag:BAG (an MCAP file or a rosbag2 folder: the bag's sequence).
Per policy: means of w, t, wO over the trip and at its end, yield rate, utility per event under
--objective, gap to the oracle (paired), 95 % intervals over trips; look-ahead vs the CIM.
All policies see the same simulated riders (common random numbers; --seed).

--sweep F.png runs the trade-off CIM (with --sweep-lookahead also the look-ahead) at each cost
in --sweep-costs and draws rider well-being against the other's well-being (numbers in F.csv).
Existing outputs are refused unless --force.

--prompt never|always|voi lets the node ask the rider one question before a decision (the
intention, or a self-report: --prompt-kinds), valued by the engine's value of information; the
rider answers with --answer-probability, flips an intention answer with --answer-flip. With
--prompt-sweep F.png the CIM of --objective runs with never, always and voi at each of
--prompt-costs, printing and plotting utility per decision against prompts per trip (paired
gains over never; the exact values too when the trip is short: alternating, <= 7 events).

--dask simulates the trips in blocks of --block-trips, block b seeded by (--seed, b): the
result depends on the seed and the block size only, not on the number of workers (it equals
--dask serial; the one-stream serial run draws other riders from the same distribution).
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    add_model_argument(p)
    p.add_argument("--trips", type=int, default=10_000, help="simulated trips per policy (default 10000)")
    p.add_argument("--events", type=int, default=10, help="events per trip (default 10; log/bag: their length)")
    p.add_argument(
        "--contributors",
        default="alternating",
        metavar="SPEC",
        help="alternating | random | log:FILE | bag:BAG (default alternating)",
    )
    p.add_argument("--first", choices=("robot", "scooter"), default="robot", help="alternating: who acts first")
    p.add_argument("--p-scooter", type=float, default=0.5, help="random: P(the scooter acts) per event (0.5)")
    p.add_argument(
        "--p-robot-yield",
        type=float,
        default=0.5,
        help="P(the robot yields) when not taken from a log or bag (default 0.5, the study's design)",
    )
    p.add_argument(
        "--intentions",
        choices=("stated", "hidden"),
        default="stated",
        help="whether riders state their intention before each decision (default stated)",
    )
    p.add_argument(
        "--report-probability", type=float, default=0.0, help="P(a self-report of w and t after an event) (default 0)"
    )
    p.add_argument("--report-sd", type=float, default=0.5, help="self-report likelihood width in bins (0.5)")
    p.add_argument(
        "--objective",
        choices=("wellbeing", "trust", "tradeoff"),
        default="wellbeing",
        help="utility the policies are judged by, and the look-ahead / oracle maximise (default wellbeing)",
    )
    p.add_argument("--yield-cost", type=float, default=0.0, metavar="C", help="cost C of yielding (tradeoff)")
    p.add_argument("--horizon", type=int, default=3, help="planning horizon H of the look-ahead policy (default 3)")
    p.add_argument("--policies", default=None, help="comma-separated subset (default: all)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", metavar="OUT", help="also write the results as JSON")
    p.add_argument("--sweep", metavar="F.png", help="trade-off sweep over --sweep-costs: PNG + CSV")
    p.add_argument(
        "--sweep-costs",
        default="0:0.5:0.05",
        metavar="A:B:STEP",
        help="costs of the sweep, from A to B inclusive (default 0:0.5:0.05)",
    )
    p.add_argument(
        "--sweep-lookahead",
        action="store_true",
        help="sweep the look-ahead policy (H = --horizon) beside the CIM (about 3x the time)",
    )
    p.add_argument("--force", action="store_true", help="replace existing outputs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_dask_argument(p, block_trips=True)
    simulate_riders.add_arguments(p)
    simulate_prompting.add_arguments(p)


def parse_costs(text: str, option: str = "--sweep-costs", upper: float = 2.0) -> list[float]:
    # imported on use: keeps numpy out of `wbt --help`
    import numpy as np

    try:
        if ":" in text:
            a, b, step = (float(x) for x in text.split(":"))
            if step <= 0 or b < a:
                raise ValueError
            costs = [round(float(c), 10) for c in np.arange(a, b + step / 2, step)]
        else:
            costs = [float(x) for x in text.split(",")]
    except ValueError:
        raise CLIError(f"{option} must be A:B:STEP with STEP > 0 and B >= A, or a comma list, got {text!r}") from None
    if any(not (0 <= c <= upper) for c in costs):
        raise CLIError(f"{option} must lie in [0, {upper:g}]")
    if len(costs) > 200:
        raise CLIError(f"{option}: at most 200 costs, got {len(costs)}")
    return costs


def contributors_of(args):
    # imported on use: keeps numpy out of `wbt --help`
    from ..simulation import Contributors

    spec = args.contributors
    if spec in ("alternating", "random"):
        return Contributors(spec, p_scooter=args.p_scooter, first=args.first)
    kind, _, path = spec.partition(":")
    if kind not in ("log", "bag") or not path:
        raise CLIError(f"--contributors must be alternating, random, log:FILE or bag:FILE, got {spec!r}")
    # imported on use: keeps numpy, mcap ('bags' extra) out of `wbt --help`
    from ..bags.mcap_io import BagError
    from ..fitting.data.event_log import EventLogError
    from ..fitting.data.study_data import load_events  # pandas (the 'fit' extra): a bag source needs none
    from ..simulation.sources import contributors_from_bag, contributors_from_log

    try:
        return contributors_from_log(load_events(path), path) if kind == "log" else contributors_from_bag(path)
    except (EventLogError, BagError, ValueError) as exc:
        raise CLIError(str(exc)) from None


def format_results(res: dict) -> list[str]:
    cfg = res["config"]
    lines = [
        f"{cfg['trips']} trips x {cfg['events']} events, contributors {cfg['contributors']}, "
        f"P(robot yields) {cfg['p_robot_yield']:g}, intentions {cfg['intentions']}, reports "
        f"P = {cfg['report_probability']:g}; seed {cfg['seed']}",
        f"judged by objective {cfg['objective']} (C = {cfg['yield_cost']:g}); look-ahead: {cfg['planning']}",
        *([f"prompting: {cfg['prompting']}"] if "prompting" in cfg else []),
        "means over trips, [95 % interval]; w, t, wO on [0, 1] (bin values of the true simulated state)",
        "",
    ]
    head = (
        f"{'policy':<17} {'mean w':>7} {'mean t':>7} {'mean wO':>7} {'end w':>6} {'end t':>6} {'end wO':>6} "
        f"{'yield':>6}  {'utility/event':<24} {'gap to oracle':<24}"
    )
    lines.append(head)
    for name, s in res["policies"].items():
        u, g = s["utility"], s["gap_to_oracle"]
        lines.append(
            f"{name:<17} {s['mean_w']['mean']:7.4f} {s['mean_t']['mean']:7.4f} {s['mean_wo']['mean']:7.4f} "
            f"{s['end_w']['mean']:6.3f} {s['end_t']['mean']:6.3f} {s['end_wo']['mean']:6.3f} "
            f"{s['yield_rate']['mean']:6.3f}  {u['mean']:.4f} [{u['ci_low']:.4f}, {u['ci_high']:.4f}]"
            f"  {g['mean']:+.4f} [{g['ci_low']:+.4f}, {g['ci_high']:+.4f}]"
            + (f"  prompts/trip {s['prompts']['mean']:.3f}" if "prompts" in s else "")
        )
    for name, c in res["comparisons"].items():
        verdict = "better" if c["ci_low"] > 0 else "worse" if c["ci_high"] < 0 else "no difference resolved"
        lines += [
            "",
            f"{name}: utility per event {c['mean']:+.5f} [{c['ci_low']:+.5f}, {c['ci_high']:+.5f}] "
            f"(paired over trips): {verdict}",
        ]
    return lines


def run(args) -> int:
    # imported on use: keeps numpy out of `wbt --help`
    from ..engine.kernels import CompiledModel
    from ..engine.lookahead import MAX_HORIZON
    from ..model import load_model
    from ..simulation import SimulationConfig, policy_names
    from ..simulation.policies import make_policy

    simulate_prompting.check(args)
    if args.riders:  # riders who differ: personalisation learning curves (cli/simulate_riders.py)
        return simulate_riders.run(args)
    if args.trips < 2:
        raise CLIError(f"--trips must be >= 2, got {args.trips}")
    if args.events < 1:
        raise CLIError(f"--events must be >= 1, got {args.events}")
    if not 1 <= args.horizon <= MAX_HORIZON:
        raise CLIError(f"--horizon must be in [1, {MAX_HORIZON}], got {args.horizon}")
    for name in ("p_scooter", "p_robot_yield", "report_probability"):
        v = getattr(args, name)
        if not 0.0 <= v <= 1.0:
            raise CLIError(f"--{name.replace('_', '-')} must be a probability in [0, 1], got {v}")
    if not (0.0 <= args.yield_cost <= 2.0):
        raise CLIError(f"--yield-cost must be in [0, 2], got {args.yield_cost}")
    if args.report_sd < 0:
        raise CLIError(f"--report-sd must be >= 0, got {args.report_sd}")
    for out in [args.json] + ([args.sweep, str(Path(args.sweep).with_suffix(".csv"))] if args.sweep else []):
        if out and Path(out).exists() and not args.force:
            raise CLIError(f"{out}: exists; pass --force to replace it")
    if args.sweep and not args.sweep.lower().endswith(".png"):
        raise CLIError(f"{args.sweep}: the sweep figure must be a .png file")
    costs = parse_costs(args.sweep_costs) if args.sweep else None
    if args.sweep:
        if importlib.util.find_spec("matplotlib") is None:
            raise CLIError("--sweep needs matplotlib (optional group 'fit': pip install 'wbt_ros[fit]')")
    model = load_model(args.model)
    cfg = SimulationConfig(
        trips=args.trips,
        events=args.events,
        contributors=contributors_of(args),
        p_robot_yield=args.p_robot_yield,
        intentions_stated=args.intentions == "stated",
        report_probability=args.report_probability,
        report_sd_bins=args.report_sd,
        objective=args.objective,
        yield_cost=args.yield_cost,
        horizon=args.horizon,
        seed=args.seed,
        progress=not args.quiet,
        prompting=simulate_prompting.prompting_of(args) if args.prompt else None,
    )
    names = policy_names(args.horizon) if args.policies is None else [p.strip() for p in args.policies.split(",")]
    try:
        cm = CompiledModel.from_model(model)
        for name in names:
            make_policy(name, cm, args.objective, args.yield_cost, cfg.planning())
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    with _one_blas_thread():  # thousands of small products: a threaded BLAS spins more than it computes
        if args.prompt_sweep:
            return simulate_prompting.run_sweep(args, model, cfg, parse_costs)
        return _run(args, model, names, cfg, costs)


def _one_blas_thread():
    """threadpoolctl's limit when installed (it comes with the 'fit' extra), else nothing."""
    try:
        from threadpoolctl import threadpool_limits  # optional: the 'fit' extra
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


def _run(args, model, names, cfg, costs) -> int:
    # imported on use: keeps numpy, json (~2 ms each) out of `wbt --help`
    import json

    from ..model.model_file import write_atomic
    from ..simulation import cost_sweep, simulate

    started, cpu = time.perf_counter(), time.process_time()
    if args.dask is not None:
        # imported on use: keeps dask ('fleet' extra) out of `wbt --help`
        from .fleet_runs import fleet_simulate

        res = fleet_simulate(args, model, names, cfg)
    else:
        res = simulate(model, names, cfg)
    res["config"]["model"] = _label(args.model, REPO_ROOT)  # repository-relative when inside it
    seconds, cpu_s = time.perf_counter() - started, time.process_time() - cpu
    print("\n".join(format_results(res)))
    print(f"({len(res['policies'])} policies x {cfg.trips} trips in {seconds:.1f} s, {cpu_s:.1f} s CPU)")
    if args.json:
        write_atomic(Path(args.json), json.dumps(res, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    if args.sweep:
        # imported on use: keeps numpy out of `wbt --help`
        from ..simulation.figure import plot_tradeoff

        started, cpu = time.perf_counter(), time.process_time()
        rows = cost_sweep(model, costs, cfg, lookahead=args.sweep_lookahead)
        sweep_s, sweep_cpu = time.perf_counter() - started, time.process_time() - cpu
        png, csv_path = plot_tradeoff(rows, args.sweep, force=args.force)
        print(
            f"\ntrade-off sweep over C = {costs[0]:g} .. {costs[-1]:g} ({len(costs)} costs, {cfg.trips} trips each, "
            f"{sweep_s:.1f} s, {sweep_cpu:.1f} s CPU):"
        )
        print(f"  {'C':>5}  {'policy':<16} {'mean w':>7} {'mean wO':>7} {'yield':>6}")
        for r in rows:
            if r["policy"].startswith(("cim-", "lookahead-")):
                print(
                    f"  {r['yield_cost']:5.2f}  {r['policy']:<16} {r['mean_w']:7.4f} {r['mean_wo']:7.4f} "
                    f"{r['yield_rate']:6.3f}"
                )
        print(f"wrote {png}\nwrote {csv_path}")
    return 0
