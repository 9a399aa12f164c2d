"""Policy simulation on the fitted model as a generative rider (numpy only; ``wbt simulate``)."""

from .policies import DecisionContext, make_policy, policy_names
from .rider import GenerativeRider
from .run import Contributors, SimulationConfig, cost_sweep, simulate, simulate_trips

__all__ = [
    "DecisionContext",
    "make_policy",
    "policy_names",
    "GenerativeRider",
    "Contributors",
    "SimulationConfig",
    "cost_sweep",
    "simulate",
    "simulate_trips",
]
