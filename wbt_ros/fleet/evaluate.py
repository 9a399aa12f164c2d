"""``wbt evaluate`` with its repeats on Dask: one task per cross-validation repeat.

Repeat ``r`` is a whole one-repeat evaluation (its own folds, refits, protocol samples,
baselines and selected model) seeded by :func:`.seeds.block_seed` ``(seed, r)``; the client
gathers each repeat's value of every metric (a one-repeat evaluation reports it as the
``mean``) and summarises them over repeats exactly as the serial evaluation does (mean and
2.5-97.5 percentile interval, ``fitting.crossval.scoring.summarise``), in repeat order.  The result
depends on the seed only, not on the number of workers; it is not the serial ``wbt evaluate
--seed S`` result, which draws every repeat from one stream (same distribution, other folds).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

from ..fitting.crossval.scoring import collect, summarise
from ..fitting.evaluation.evaluate import EvaluationConfig, evaluate
from .seeds import block_seed

INTERVAL_KEYS = {"mean", "ci_low", "ci_high"}


@dataclass(frozen=True)
class RepeatJob:
    index: int
    config: EvaluationConfig
    data_path: str | None


def evaluate_repeat(job: RepeatJob, events=None) -> dict:
    """One repeat (``events``: the tidy log, shipped once to every worker)."""
    cfg = replace(job.config, repeats=1, seed=block_seed(job.config.seed, job.index), progress=False)
    return evaluate(events, cfg, data_path=job.data_path)


def _intervals(d: dict, prefix=()):
    """``(path, node)`` of every ``{mean, ci_low, ci_high, ...}`` node of a result."""
    for key, value in d.items():
        if isinstance(value, dict):
            if INTERVAL_KEYS <= value.keys():
                yield prefix + (key,), value
            else:
                yield from _intervals(value, prefix + (key,))


def merge_repeats(results: list[dict], seed: int) -> dict:
    """One-repeat results -> the result over all repeats (same keys as ``evaluate``)."""
    store: dict = {}
    for res in results:
        for path, node in _intervals(res):
            collect(store, path, node["mean"])
    merged = copy.deepcopy(results[0])
    summary = summarise(store)
    for path, node in _intervals(merged):
        value = summary
        for key in path:
            value = value[key]
        node.update(value)
    loglik = merged.get("loglik", {})
    for alt in loglik.get("alternatives", {}).values():
        alt["delta_vs_paper_structure"] = alt["mean"] - loglik[alt["network"]]["mean"]
    if "winner" in loglik:
        for network in loglik["winner"]:
            candidates = {network: loglik[network]["mean"]}
            candidates.update({n: a["mean"] for n, a in loglik["alternatives"].items() if a["network"] == network})
            loglik["winner"][network] = max(candidates, key=lambda name: candidates[name])
    meta = merged["meta"]
    meta["seed"], meta["repeats"] = seed, len(results)
    meta["seconds"] = round(sum(r["meta"]["seconds"] for r in results), 3)
    meta["repeat_seeds"] = "repeat r: SeedSequence([seed, r]) (wbt evaluate --dask)"
    return merged


def evaluate_fleet(events, config: EvaluationConfig, data_path=None, client=None) -> dict:
    """Every repeat of ``config`` as its own task (on ``client``, or here), merged in order."""
    from .cluster import map_partitions

    jobs = [RepeatJob(r, config, None if data_path is None else str(data_path)) for r in range(config.repeats)]
    results = map_partitions(evaluate_repeat, jobs, client, config.progress, "wbt evaluate", shared=events)
    return merge_repeats(results, config.seed)
