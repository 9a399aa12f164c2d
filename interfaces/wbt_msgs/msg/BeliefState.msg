# The live belief: the rider's (w, t) and each tracked other road user's wO.
# Published on wellbeing_trust/belief_state (reliable, volatile) whenever it changes.

# stamp: stamp of the latest event applied.
std_msgs/Header header
string trip_id
# Bin values of w, t and wO (on [0, 1]): 0.0, 0.2, ..., 1.0.
float64[6] bin_values
# P(w in bin k), P(t in bin k): marginals of the rider's joint (w, t) belief.
float64[6] p_wellbeing
float64[6] p_trust
float64 mean_wellbeing
float64 sd_wellbeing
float64 mean_trust
float64 sd_trust
# P(rider intention = yield) for the next scooter decision (0 or 1 once it is known).
float64 p_intention_yield
# Interaction events (other's or scooter's actions, decision timeouts) applied since the
# last reset or new trip.
uint64 events_applied
# The other road user of the open (or the last) decision; others[0] is its belief.
string focused_other_id
OtherBelief[] others
