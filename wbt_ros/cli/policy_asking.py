"""``wbt policy --asking F.png``: the realised value of asking for the intention on the study.

Kept apart from ``policy_cmd`` (two hooks there: the arguments and one call in ``run``); the
computation is :mod:`wbt_ros.fitting.off_policy.value_of_asking`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CLIError
from .common import add_data_argument, on_study

#: What the three objectives are shown at: the trade-off at the command's --yield-cost.
OBJECTIVES = ("wellbeing", "trust", "tradeoff")


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("the value of asking, on the study (issue 32; docs/REPRODUCTION.md section 10)")
    g.add_argument(
        "--asking",
        metavar="F.png",
        help="at the study's decisions with a stated intention: how often knowing it changed the "
        "recommendation and what it was worth (PNG + CSV; needs --data or $WBT_STUDY_DATA)",
    )
    add_data_argument(g)  # type: ignore[arg-type]  # an argument group takes add_argument alike
    g.add_argument("--bootstrap", type=int, default=2000, help="--asking: rider-bootstrap resamples (default 2000)")
    g.add_argument("--seed", type=int, default=0, help="--asking: bootstrap seed (default 0)")


def check(args) -> None:
    """One-line CLIErrors for the --asking options (before anything is computed)."""
    if not args.asking:
        return
    if not args.asking.lower().endswith(".png"):
        raise CLIError(f"{args.asking}: --asking must name a .png file")
    for out in (Path(args.asking), Path(args.asking).with_suffix(".csv")):
        if out.exists() and not args.force:
            raise CLIError(f"{out}: exists; pass --force to replace it")
    if not 10 <= args.bootstrap <= 100_000:
        raise CLIError(f"--bootstrap must be in [10, 100000], got {args.bootstrap}")


def table_lines(res: dict) -> list[str]:
    """One line per objective: changed share, realised and expected value, value where changed."""
    ci = lambda e: f"{e['mean']:.4f} [{e['ci_low']:.4f}, {e['ci_high']:.4f}]"  # noqa: E731
    lines = [
        f"{'objective':<16} {'changed':>16}  {'realised value':<26} {'expected value (VOI)':<26} "
        f"{'value where changed':<26}"
    ]
    for r in res["results"]:
        name = r["objective"] + (f" C={r['yield_cost']:g}" if r["objective"] == "tradeoff" else "")
        changed = f"{r['changed_count']}/{r['decisions']} ({100 * r['changed']['mean']:.0f} %)"
        lines.append(
            f"{name:<16} {changed:>16}  {ci(r['realised_value']):<26} {ci(r['expected_value']):<26} "
            f"{ci(r['changed_value']):<26}"
        )
    return lines


def _header(m: dict) -> str:
    """The line above the table: what the values are of (``m``: the result's meta)."""
    return (
        f"\nthe value of asking for the intention, on the study ({m['riders']} riders, {m['stated_decisions']} of "
        f"{m['decisions']} decisions with a stated intention; 95 % rider-bootstrap intervals, {m['bootstrap']} "
        f"resamples, seed {m['seed']}; utility units):"
    )


def run(args, model) -> None:
    # imported on use: keeps numpy, pandas out of `wbt --help`
    from ..fitting.off_policy.value_of_asking import value_of_asking
    from ..fitting.off_policy.value_of_asking_figure import asking_figure
    from ..paths import REPO_ROOT
    from .report_cmd import _label

    objectives = tuple((o, args.yield_cost if o == "tradeoff" else 0.0) for o in OBJECTIVES)
    _, res = on_study(
        args, lambda df: value_of_asking(df, model, objectives, args.bootstrap, args.seed), _header, table_lines
    )
    m = res["meta"]
    print(
        "(the study never prompted: every rider was asked before every decision, so these are the model's "
        "values on its own beliefs, not measured gains of asking)"
    )
    title = (
        f"Knowing the stated intention, at the study's {m['stated_decisions']} decisions ({m['riders']} riders)\n"
        f"model {_label(args.model, REPO_ROOT)}; 95 % rider-bootstrap intervals"
    )
    png, csv_path = asking_figure(res, args.asking, title, force=args.force)
    print(f"wrote {png}\nwrote {csv_path}")
