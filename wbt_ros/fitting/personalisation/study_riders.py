"""The study as rides: each participant rode twice, one robot and one scooter event a ride.

Per rider (row) and event 0..3 (columns; 0 robot and 1 scooter on ride 0, 2 robot and 3
scooter on ride 1): the action, the stated intention (scooter events; -1 for robot events),
and the measured well-being and trust after the event as bins 0..5.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...model.discretize import likert_to_bin
from ...riders.trip import ROBOT, SCOOTER, Trip, TripStep, bins_likelihood

CONTRIBUTORS = (ROBOT, SCOOTER, ROBOT, SCOOTER)
#: What personalisation is given of the first ride: ``observed`` = what a deployment sees
#: (actions and stated intentions; the study asked no self-report a deployment would, so
#: none), ``measured`` = also every measurement (w and t after each event, as hard bins).
SETTINGS = ("observed", "measured")
#: How a ride starts (:meth:`StudyRiders.trip`): from the population prior then the first event
#: (what the node does: it has no measurement before a trip's first event), or at the measured
#: state after the first event (what the prior's initial CPDs were fitted on).
STARTS = ("prior", "measured")


@dataclass(frozen=True)
class StudyRiders:
    ids: list[str]
    action: np.ndarray  # (n, 4) 0 unyield, 1 yield
    intention: np.ndarray  # (n, 4), -1 where none (robot events)
    w: np.ndarray  # (n, 4) bins
    t: np.ndarray  # (n, 4) bins

    def __len__(self) -> int:
        return len(self.ids)

    def trip(self, rider: int, ride: int, setting: str, start: str = "prior") -> Trip:
        """Ride ``ride`` (0 or 1) of rider ``rider`` as a trip, with the evidence of ``setting``.

        ``start`` (see :data:`STARTS`): ``prior`` = the population prior, then the ride's first
        (robot) event; ``measured`` = the prior *is* the state after that first event -- the
        measurement the prior's CPDs were fitted on -- observed as hard evidence (``measured``
        setting only), and only the second event is a transition.
        """
        if setting not in SETTINGS:
            raise ValueError(f"setting must be one of {SETTINGS}, got {setting!r}")
        if start not in STARTS or (start == "measured" and setting != "measured"):
            raise ValueError(f"start must be one of {STARTS} ('measured' with the measured setting), got {start!r}")
        first = 2 * ride
        if start == "measured":
            before = bins_likelihood(int(self.w[rider, first]), int(self.t[rider, first]))
            k = first + 1
            intention = int(self.intention[rider, k]) if self.intention[rider, k] >= 0 else None
            after = bins_likelihood(int(self.w[rider, k]), int(self.t[rider, k]))
            return Trip((TripStep(CONTRIBUTORS[k], int(self.action[rider, k]), intention, after=after),), before)
        steps = []
        for k in (first, first + 1):
            intention = int(self.intention[rider, k]) if self.intention[rider, k] >= 0 else None
            after = bins_likelihood(int(self.w[rider, k]), int(self.t[rider, k])) if setting == "measured" else None
            steps.append(TripStep(CONTRIBUTORS[k], int(self.action[rider, k]), intention, after=after))
        return Trip(tuple(steps))


def study_riders(df) -> StudyRiders:
    """From a tidy event log with the study's shape (4 events a rider, robot/scooter/robot/scooter,
    every score measured); a log of another shape raises ValueError naming the rider."""
    ids, action, intention, w, t = [], [], [], [], []
    for pid, rows in df.groupby("participant", sort=False):
        rows = rows.sort_values("event")
        if list(rows["contributor"]) != list(CONTRIBUTORS):
            raise ValueError(f"rider {pid}: not the study's four events (robot, scooter, robot, scooter)")
        if rows["wellbeing"].isna().any() or rows["trust"].isna().any():
            raise ValueError(f"rider {pid}: a score is missing")
        acts = np.where(
            rows["contributor"] == ROBOT, rows["robot_action"].fillna(-1), rows["scooter_action"].fillna(-1)
        )
        ids.append(str(pid))
        action.append(acts.astype(int))
        intention.append(rows["intention"].fillna(-1).to_numpy(dtype=int))
        w.append([likert_to_bin(x) for x in rows["wellbeing"]])
        t.append([likert_to_bin(x) for x in rows["trust"]])
    return StudyRiders(ids, np.array(action), np.array(intention), np.array(w), np.array(t))
