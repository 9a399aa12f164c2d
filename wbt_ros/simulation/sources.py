"""Contributor sequences taken from recorded data: a tidy event log (or the study) or an MCAP bag.

Only *who acts* and *what the robot did* are taken; the scooter's actions are the simulated
policy's, the rider's states and intentions the generative rider's.  An event log comes in
already loaded (its columns): loading it is the offline side's (``fitting``, pandas), which
sits above the simulation, so the caller (``wbt simulate``) loads it.  mcap is imported here
only (never on the node's path).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from msg_adapters.inputs import InvalidMessage, event_from_message

from ..bags.replay import input_messages, read_input_bag
from ..engine import batch
from ..engine.events import RobotAction, ScooterAction
from .run import Contributors

if TYPE_CHECKING:  # for the annotation only: this module must import without the 'fit' extra
    import pandas as pd


def _fixed(sequences: list[list[tuple[int, int]]], source: str) -> Contributors:
    sequences = [s for s in sequences if s]
    if not sequences:
        raise ValueError(f"{source}: no robot or scooter events to take contributors from")
    k_max = max(len(s) for s in sequences)
    kinds = np.full((len(sequences), k_max), batch.PAD, dtype=np.int64)
    robot = np.full((len(sequences), k_max), -1, dtype=np.int64)
    for r, seq in enumerate(sequences):
        for k, (kind, action) in enumerate(seq):
            kinds[r, k] = kind
            robot[r, k] = action
    return Contributors("fixed", kinds=kinds, robot_actions=robot, source=source)


def contributors_from_log(events: pd.DataFrame | Mapping[str, Iterable], source: str) -> Contributors:
    """One sequence per participant of a tidy event log (a DataFrame, or any mapping of its
    ``participant``, ``contributor`` and ``robot_action`` columns) read from ``source``."""
    sequences: dict[str, list] = {}
    for pid, who, robot in zip(events["participant"], events["contributor"], events["robot_action"]):
        kind = batch.SCOOTER if who == "scooter" else batch.ROBOT
        sequences.setdefault(str(pid), []).append((kind, -1 if kind == batch.SCOOTER else int(robot)))
    return _fixed(list(sequences.values()), source)


def contributors_from_bag(path: str | os.PathLike, namespace: str | None = None) -> Contributors:
    """The bag's robot and scooter action messages with valid values, in log-time order (one sequence;
    protocol order is not checked: only who acted and the robot's action are used)."""
    bag = read_input_bag(path)
    inputs, _ = input_messages(bag, namespace)
    seq = []
    for item in inputs:
        try:
            ev = event_from_message(item.relative_topic, item.message.value)
        except InvalidMessage:
            continue
        if isinstance(ev, RobotAction) and ev.action in (0, 1):
            seq.append((batch.ROBOT, int(ev.action)))
        elif isinstance(ev, ScooterAction) and ev.action in (0, 1):
            seq.append((batch.SCOOTER, -1))
    return _fixed([seq], str(path))
