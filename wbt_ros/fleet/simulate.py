"""``wbt simulate`` in blocks of trips: each block its own seed, moments reduced in block order.

Block ``b`` simulates ``block_trips`` trips (the last block the rest) with
``simulation.simulate_trips`` seeded by :func:`.seeds.block_seed` ``(seed, b)``, and returns,
for every summary the serial ``simulate`` prints (each policy's metrics, its gap to the oracle,
look-ahead minus CIM), the count, mean and sum of squared deviations of the per-trip values.
The client combines them in block order (Chan et al.'s pairwise update), so the result depends
on the seed and ``block_trips`` only, never on the number of workers.  With fixed contributor
sequences (``log:``/``bag:``) block ``b``'s trip ``n`` takes sequence ``(b * block_trips + n) % m``,
as trip ``b * block_trips + n`` of one serial run would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..model.model_file import WBTModel
from ..simulation.run import METRICS, Z95, SimulationConfig, describe_config, simulate_trips
from .seeds import block_seed

DEFAULT_BLOCK_TRIPS = 50_000


@dataclass(frozen=True)
class SimulationBlock:
    index: int
    trips: int
    first_trip: int
    model: WBTModel
    names: tuple[str, ...]
    config: SimulationConfig


def _moments(x: np.ndarray) -> tuple[int, float, float]:
    x = np.asarray(x, dtype=float)
    x = x[~np.isnan(x)]
    if len(x) == 0:
        return 0, 0.0, 0.0
    mean = float(x.mean())
    return int(len(x)), mean, float(((x - mean) ** 2).sum())


def _combine(a: tuple[int, float, float], b: tuple[int, float, float]) -> tuple[int, float, float]:
    na, ma, sa = a
    nb, mb, sb = b
    if nb == 0:
        return a
    if na == 0:
        return b
    n = na + nb
    delta = mb - ma
    return n, ma + delta * nb / n, sa + sb + delta * delta * na * nb / n


def _interval(m: tuple[int, float, float]) -> dict[str, float]:
    """``simulation.run.interval`` from moments: mean and 95 % normal interval."""
    n, mean, ss = m
    if n == 0:
        return {"mean": math.nan, "ci_low": math.nan, "ci_high": math.nan, "n": 0}
    half = Z95 * math.sqrt(ss / (n - 1)) / math.sqrt(n) if n > 1 else math.nan
    return {"mean": mean, "ci_low": mean - half, "ci_high": mean + half, "n": n}


def simulate_block(block: SimulationBlock) -> dict[tuple[str, ...], tuple[int, float, float]]:
    """Moments of every summary over one block's trips."""
    cfg = replace(block.config, trips=block.trips, seed=block_seed(block.config.seed, block.index), progress=False)
    con = cfg.contributors
    if con.mode == "fixed":  # this block's trips take the sequences the serial run's would
        shift = -(block.first_trip % len(con.fixed_kinds()))
        robot = None if con.robot_actions is None else np.roll(con.robot_actions, shift, axis=0)
        cfg = replace(
            cfg, contributors=replace(con, kinds=np.roll(con.fixed_kinds(), shift, axis=0), robot_actions=robot)
        )
    per_trip = simulate_trips(block.model, list(block.names), cfg)
    out: dict[tuple[str, ...], tuple[int, float, float]] = {}
    oracle_u = per_trip["oracle"]["utility"]
    cim_name = f"cim-{cfg.objective}"
    for name, m in per_trip.items():
        for metric in METRICS:
            out[("policies", name, metric)] = _moments(m[metric])
        out[("policies", name, "gap_to_oracle")] = _moments(oracle_u - m["utility"])
        if name.startswith("lookahead-h") and cim_name in per_trip:
            out[("comparisons", f"{name} - {cim_name}")] = _moments(m["utility"] - per_trip[cim_name]["utility"])
    return out


def simulate_fleet(
    model: WBTModel, names, cfg: SimulationConfig, block_trips: int = DEFAULT_BLOCK_TRIPS, client=None
) -> dict:
    """``simulation.simulate``'s result, computed in blocks of ``block_trips`` trips (see module doc)."""
    from .cluster import map_partitions

    if block_trips < 2:
        raise ValueError(f"block_trips must be >= 2, got {block_trips}")
    names = tuple(dict.fromkeys(list(names) + ["oracle"]))
    blocks = [
        SimulationBlock(b, min(block_trips, cfg.trips - lo), lo, model, names, cfg)
        for b, lo in enumerate(range(0, cfg.trips, block_trips))
    ]
    parts = map_partitions(simulate_block, blocks, client, cfg.progress, "wbt simulate")
    total = dict(parts[0])
    for part in parts[1:]:
        for key, m in part.items():
            total[key] = _combine(total[key], m)
    res: dict = {"policies": {name: {} for name in names}, "comparisons": {}}
    for key, m in total.items():
        node = res
        for k in key[:-1]:
            node = node[k]
        node[key[-1]] = _interval(m)
    res["config"] = describe_config(cfg)
    res["config"]["blocks"] = {
        "trips_per_block": block_trips,
        "blocks": len(blocks),
        "seeds": "SeedSequence([seed, block])",
    }
    return res
