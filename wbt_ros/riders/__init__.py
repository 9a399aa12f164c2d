"""Per-rider personalisation (numpy and the standard library only: it runs in the node).

* :mod:`.trip` -- what a trip's evidence is (actions, stated intentions, self-reports).
* :mod:`.counts` -- expected counts per rider CPD, the tables personalisation adds up.
* :mod:`.smoothing` -- exact forward-backward over a trip's latent (w, t): its expected counts.
* :mod:`.posterior` -- the rider's model: population pseudo-counts at strength ``s`` plus counts.
* :mod:`.rider_id` -- the bounds on a rider id.
* :mod:`.store` -- the SQLite rider store.
"""

from .counts import PERSONALISED_CPDS, RiderCounts, zero_counts
from .posterior import rider_model
from .smoothing import TripSmoothing, smooth_trip
from .trip import ROBOT, SCOOTER, Trip, TripStep, bins_likelihood, report_likelihood

__all__ = [
    "PERSONALISED_CPDS",
    "RiderCounts",
    "zero_counts",
    "rider_model",
    "TripSmoothing",
    "smooth_trip",
    "ROBOT",
    "SCOOTER",
    "Trip",
    "TripStep",
    "bins_likelihood",
    "report_likelihood",
]
