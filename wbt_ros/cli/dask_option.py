"""The ``--dask [ADDRESS]`` option shared by the offline commands that scale with data.

No ADDRESS: a Dask LocalCluster sized to the machine (one worker process per core); an
ADDRESS (``tcp://HOST:8786``): an existing scheduler; ``serial``: the same partitioned
computation in this process, without Dask (the reference a Dask run equals).  Dask is the
``fleet`` extra, imported only when the option is given (wbt_ros.fleet.cluster).
"""

from __future__ import annotations

import argparse
import contextlib

from . import CLIError

SERIAL = "serial"
HELP = (
    "run on Dask: a LocalCluster sized to the machine (no ADDRESS), the scheduler at ADDRESS "
    "(tcp://HOST:8786), or 'serial' (the same partitioned run in this process, no Dask)"
)


def add_dask_argument(p: argparse.ArgumentParser, block_trips: bool = False) -> None:
    """``--dask [ADDRESS]``; with ``block_trips`` also ``--block-trips N`` (``wbt simulate``)."""
    p.add_argument("--dask", nargs="?", const="local", default=None, metavar="ADDRESS", help=HELP)
    if block_trips:
        p.add_argument(
            "--block-trips",
            type=int,
            default=50_000,
            metavar="N",
            help="with --dask: trips per task, each block its own seed (default 50000)",
        )


@contextlib.contextmanager
def dask_client(address: str | None):
    """``None`` for 'serial', else a ``distributed.Client``; faults become one-line CLIErrors."""
    if address == SERIAL:
        yield None
        return
    # imported on use: keeps dask ('fleet' extra) out of `wbt --help`
    from ..fleet.cluster import ClusterError, fleet_client

    with contextlib.ExitStack() as stack:
        try:
            client = stack.enter_context(fleet_client(address))
        except ClusterError as exc:
            raise CLIError(str(exc)) from None
        yield client


def fleet_errors():
    """The exceptions of a fleet run that are the user's input (shown as one line)."""
    from ..fitting.data.event_log import EventLogError
    from ..fleet.partitions import PartitionError

    return (EventLogError, PartitionError)
