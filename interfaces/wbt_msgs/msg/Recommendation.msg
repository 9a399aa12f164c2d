# The recommended scooter action for the open (or the next) decision.
# Published latched (reliable, transient local, depth 1) on wellbeing_trust/recommendation
# whenever it is due or changes (also when a late event changed it).

uint8 ACTION_UNYIELD = 0
uint8 ACTION_YIELD = 1

# stamp: stamp of the latest event applied (time of the state the recommendation is for).
std_msgs/Header header
string trip_id
# 1, 2, ... per decision over the node's life (0 = before the first decision).
uint64 decision_id
# true while the decision is open (contributor scooter seen, no scooter action yet).
bool decision_open
# The other road user the decision concerns (its wO enters the trade-off objective).
string other_id
uint8 action
# Expected utility of [unyield, yield] under objective.
float64[2] expected_utility
# wellbeing, trust or tradeoff.
string objective
# Cost of yielding in the trade-off objective (utility units).
float64 yield_cost
# Whether the rider's intention for this decision was known.
bool intention_known
