"""``wbt simulate --prompt ...`` and ``--prompt-sweep F.png``: asking the simulated rider (issue 32).

Kept apart from ``simulate_cmd`` (hooks there: the arguments, the checks, the configuration and
one branch in ``run``); the simulation is :mod:`wbt_ros.simulation.prompting` and
:mod:`wbt_ros.simulation.prompting_sweep`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from . import CLIError

POLICIES = ("never", "always", "voi")
KINDS = ("intention", "wellbeing", "trust", "wellbeing_trust")


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("asking the rider before a decision (issue 32; docs/fitting.md, 'Prompting the rider')")
    g.add_argument(
        "--prompt",
        choices=POLICIES,
        default=None,
        help="prompting policy: never, always, or voi (ask when the value of information > --prompt-cost); "
        "default: no prompting at all (the plain simulation)",
    )
    g.add_argument(
        "--prompt-cost", type=float, default=0.02, metavar="c", help="voi: cost of a question, utility units (0.02)"
    )
    g.add_argument(
        "--prompt-kinds",
        default="intention",
        metavar="K,..",
        help=f"questions the node may ask, one a decision: {', '.join(KINDS)} (default intention)",
    )
    g.add_argument("--answer-probability", type=float, default=1.0, help="P(the rider answers a question) (1)")
    g.add_argument("--answer-flip", type=float, default=0.0, help="P(an intention answer is the other one) (0)")
    g.add_argument(
        "--answer-report-sd",
        type=float,
        default=None,
        help="the rider's self-report noise in bins (default: --report-sd, the node's own likelihood)",
    )
    g.add_argument(
        "--prompt-sweep",
        metavar="F.png",
        help="instead of the policy table: never, always and voi at every --prompt-costs with the CIM of "
        "--objective; utility per decision against prompts per trip (PNG + CSV), exact where enumerable",
    )
    g.add_argument(
        "--prompt-costs", default="0:0.06:0.005", metavar="A:B:STEP", help="costs of --prompt-sweep (0:0.06:0.005)"
    )


def prompting_of(args):
    """The :class:`~wbt_ros.simulation.prompting.Prompting` of the options (None: no --prompt)."""
    if args.prompt is None and not args.prompt_sweep:
        return None
    # imported on use: keeps numpy out of `wbt --help`
    from ..simulation.prompting import AnswerModel, Prompting

    kinds = tuple(k.strip() for k in args.prompt_kinds.split(",") if k.strip())
    try:
        answers = AnswerModel(args.answer_probability, args.answer_flip, args.answer_report_sd)
        return Prompting(args.prompt or "never", kinds, args.prompt_cost, answers)
    except ValueError as exc:
        raise CLIError(str(exc)) from None


def check(args) -> None:
    """One-line CLIErrors for the prompting options (before anything is simulated)."""
    prompting_of(args)
    if args.riders and (args.prompt or args.prompt_sweep):
        raise CLIError("--riders does not prompt (no --prompt / --prompt-sweep with it)")
    if not args.prompt_sweep:
        return
    if not args.prompt_sweep.lower().endswith(".png"):
        raise CLIError(f"{args.prompt_sweep}: --prompt-sweep must name a .png file")
    for out in (Path(args.prompt_sweep), Path(args.prompt_sweep).with_suffix(".csv")):
        if out.exists() and not args.force:
            raise CLIError(f"{out}: exists; pass --force to replace it")
    if args.dask is not None:
        raise CLIError("--prompt-sweep runs in one process (no --dask)")
    # imported on use: keeps importlib's spec machinery out of `wbt --help`
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        raise CLIError("--prompt-sweep needs matplotlib (optional group 'fit': pip install 'wbt_ros[fit]')")


def run_sweep(args, model, cfg, parse_costs) -> int:
    # imported on use: keeps numpy, matplotlib out of `wbt --help`
    from ..simulation.prompting_figure import plot_prompting
    from ..simulation.prompting_sweep import exact_note, prompting_sweep

    costs = parse_costs(args.prompt_costs, "--prompt-costs", 10.0)
    prompting = prompting_of(args)
    started, cpu = time.perf_counter(), time.process_time()
    rows = prompting_sweep(model, costs, cfg, prompting.kinds, prompting.answers)
    seconds, cpu_s = time.perf_counter() - started, time.process_time() - cpu
    note = exact_note(cfg)
    print(
        f"prompting sweep: {cfg.trips} trips x {cfg.n_events()} events, contributors {cfg.contributors.describe()}, "
        f"CIM of {cfg.objective} (C = {cfg.yield_cost:g}), intentions {'stated' if cfg.intentions_stated else 'hidden'}"
        f" unless asked; {prompting.describe().split('; ', 1)[1]}; questions {', '.join(prompting.kinds)}; "
        f"seed {cfg.seed}; means [95 % intervals over trips]"
    )
    print(f"{'policy':<7} {'cost':>6}  {'prompts/trip':<22} {'utility/decision':<26} {'gain over never':<28} exact")
    for r in rows:
        exact = "" if note else f"{r['exact_prompts_per_trip']:.3f} prompts, {r['exact_utility_per_decision']:.5f}"
        cost = "" if r["policy"] != "voi" else f"{r['cost']:g}"
        print(
            f"{r['policy']:<7} {cost:>6}  {r['prompts_per_trip']:.3f} "
            f"[{r['prompts_ci_low']:.3f}, {r['prompts_ci_high']:.3f}]"
            f"  {r['utility_per_decision']:.5f} [{r['utility_ci_low']:.5f}, {r['utility_ci_high']:.5f}]"
            f"  {r['gain_vs_never']:+.5f} [{r['gain_ci_low']:+.5f}, {r['gain_ci_high']:+.5f}]  {exact}"
        )
    if note:
        print(f"(no exact values: {note})")
    print(f"({len(rows)} runs x {cfg.trips} trips in {seconds:.1f} s, {cpu_s:.1f} s CPU)")
    title = (
        f"What prompting buys: {cfg.trips} simulated trips of {cfg.n_events()} events, CIM of {cfg.objective}, "
        f"seed {cfg.seed}\n{prompting.describe().split('; ', 1)[1]}; questions: {', '.join(prompting.kinds)}"
    )
    png, csv_path = plot_prompting(rows, args.prompt_sweep, title, force=args.force)
    print(f"wrote {png}\nwrote {csv_path}")
    return 0
