# A question worth asking the rider now, for the open decision: what asking is worth to the
# recommendation (the online value of information, wbt_ros/engine/query_value.py) exceeds the
# node's cost of asking that kind (parameter query_costs). Published latched (reliable,
# transient local, depth 1) on wellbeing_trust/query, at most once per decision and no more
# often than query_min_interval_s; only when query_costs is set (off by default).
# The answer goes back as an interaction/events rider_intention or rider_report.

# The button: will you yield? (a rider_intention answers it)
uint8 KIND_INTENTION = 0
# A 1..7 rating of well-being (a rider_report with wellbeing)
uint8 KIND_WELLBEING = 1
# A 1..7 rating of trust in the scooter (a rider_report with trust)
uint8 KIND_TRUST = 2
# Both ratings in one report
uint8 KIND_WELLBEING_TRUST = 3

# stamp: stamp of the latest event applied (the state the value was computed from).
std_msgs/Header header
string trip_id
# The open decision this question is for (Recommendation.decision_id).
uint64 decision_id
uint8 kind
# Expected gain in utility from asking before the scooter acts: utility units of objective
# (w or t on [0, 1], w + wO - yield_cost for tradeoff), summed over the planning horizon.
float64 value_of_information
# The cost of asking this kind (query_costs) that value_of_information exceeded.
float64 cost
# wellbeing, trust or tradeoff (the recommendation's objective).
string objective
