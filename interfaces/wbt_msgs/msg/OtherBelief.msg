# The belief over one other road user's well-being wO.
string other_id
# P(wO in bin k) for bins 0.0, 0.2, ..., 1.0.
float64[6] p_wellbeing
float64 mean_wellbeing
float64 sd_wellbeing
# Stamp of the latest event that named this road user (0 = none yet).
builtin_interfaces/Time last_seen
