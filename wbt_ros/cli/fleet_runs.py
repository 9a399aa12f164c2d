"""The ``--dask`` branches of ``wbt fit``, ``wbt evaluate`` and ``wbt simulate`` (wbt_ros.fleet).

Each turns the command's arguments into a fleet run, opens the client (``dask_option``) and
turns the fleet's input faults into one-line CLIErrors; the command prints and writes as it
does serially.
"""

from __future__ import annotations

import sys
from collections import Counter

from . import CLIError
from .dask_option import dask_client, fleet_errors


def fleet_fit(args):
    """(data spec, model, metadata of the data, training-table rows) of a fit over partitions."""
    # imported on use: keeps numpy, pandas, dask out of `wbt --help`
    from ..fleet.fit import data_sha256, fit_fleet
    from ..fleet.partitions import TABLE_KINDS, find_partitions

    if args.data is None:
        raise CLIError("--dask needs --data DIR|GLOB (the partitions of a fleet log)")
    try:
        partitions = find_partitions(args.data, kinds=TABLE_KINDS)
        with dask_client(args.dask) as client:
            bar = sys.stderr.isatty()  # a progress bar at a terminal only
            model, total = fit_fleet(partitions, args.prior, args.alpha, args.ess, client, progress=bar)
    except fleet_errors() as exc:
        raise CLIError(str(exc)) from None
    kinds = Counter(p.kind for p in partitions)
    data_meta = {
        "file": str(args.data),
        "sha256": data_sha256(total.files),
        "sha256_of": "the sha256sum listing of the partitions (path order)",
        "format": "fleet log: " + ", ".join(f"{n} {k} partition(s)" for k, n in sorted(kinds.items())),
        "participants": int(len(total.participants)),
        "events": int(total.events),
    }
    model.metadata["estimator"] = "counts summed over partitions (= the serial fit, bit for bit)"
    return args.data, model, data_meta, total.transitions


def fleet_evaluate(args, events, config, data):
    """``evaluate``'s result with one Dask task per repeat (repeat r seeded by (seed, r))."""
    # imported on use: keeps numpy, dask out of `wbt --help`
    from ..fleet.evaluate import evaluate_fleet

    with dask_client(args.dask) as client:
        return evaluate_fleet(events, config, data_path=str(data), client=client)


def fleet_simulate(args, model, names, cfg):
    """``simulate``'s result in blocks of ``--block-trips`` trips, one Dask task per block."""
    # imported on use: keeps numpy, dask out of `wbt --help`
    from ..fleet.simulate import simulate_fleet

    if args.sweep:
        raise CLIError("--sweep runs without --dask (the sweep is one process's run)")
    if args.block_trips < 2:
        raise CLIError(f"--block-trips must be >= 2, got {args.block_trips}")
    with dask_client(args.dask) as client:
        return simulate_fleet(model, names, cfg, args.block_trips, client)
