# One thing that happened in a scooter interaction, stamped with when it happened.
#
# Publish on interaction/events (reliable, volatile). The node applies events in
# header.stamp order: an event that arrives late but within reorder_window_s is put in its
# place (the belief is rewound and the later events re-applied, exactly); one older than the
# window is rejected. Two messages with the same stamp, kind, producer, other_id, trip_id and
# content are the same event: the second is dropped (and counted).

# What happened (kind).
uint8 KIND_CONTRIBUTOR = 1       # who acts next: see contributor (scooter opens a decision)
uint8 KIND_OTHER_ACTION = 2      # the other road user's action: see action
uint8 KIND_RIDER_INTENTION = 3   # the rider's preferred scooter action for the open decision: see action
uint8 KIND_SCOOTER_ACTION = 4    # what the scooter did; closes the open decision: see action
uint8 KIND_RIDER_REPORT = 5      # rider self-report: see wellbeing, trust

# contributor values (KIND_CONTRIBUTOR)
uint8 CONTRIBUTOR_OTHER = 0      # the other road user acts next ("robot" on the std_msgs topic)
uint8 CONTRIBUTOR_SCOOTER = 1    # the scooter acts next: a decision opens, a recommendation is published

# action values (KIND_OTHER_ACTION, KIND_RIDER_INTENTION, KIND_SCOOTER_ACTION)
uint8 ACTION_UNYIELD = 0
uint8 ACTION_YIELD = 1

# wellbeing / trust value meaning "not reported" (KIND_RIDER_REPORT)
float64 NOT_REPORTED = 0.0

# stamp: when the event happened (the producer's clock, ROS time); frame_id unused.
std_msgs/Header header
# The rider's trip (or rider) id. An event with a new trip id starts a new trip from the
# prior; "" = the current trip.
string trip_id
# The rider, an opaque id (no personal data; the bounds of trip_id, never read as a name).
# Read when an event starts a trip: the trip's rider is fixed by its first event, and an event
# naming another rider within that trip is rejected. "" = the node's rider_id parameter.
string rider_id
# The other road user this event concerns (a robot, a pedestrian); "" = the default one.
# Rider intention and rider report concern the rider only and ignore it.
string other_id
# Who published this event (e.g. "planner", "perception", "hmi"): part of its identity.
string producer
uint8 kind
uint8 contributor
uint8 action
# Rider self-report on the questionnaire's 1..7 scale; NOT_REPORTED (0) = not reported.
float64 wellbeing
float64 trust
