# A tube-collision alert from the reach node (/reach/alerts and /uavN/alert): the agent's reachable tube
# touches another agent's or a piloted aircraft's tube (inflated by the required separation).
uint8 OTHER_AGENT=0
uint8 OTHER_AIRCRAFT=1

uint8 SEVERITY_CLEAR=0               # no conflict any more (sent once when a conflict clears)
uint8 SEVERITY_SEPARATION=1          # agent-agent separation may be lost
uint8 SEVERITY_WELL_CLEAR=2          # well-clear volume (610 m / 76 m) vs a piloted aircraft may be entered
uint8 SEVERITY_NMAC=3                # NMAC volume (152 m / 30 m) vs a piloted aircraft may be entered

std_msgs/Header header               # stamp: time of the states the tubes were computed from
uint32 agent_id
uint32 other_id
uint8 other_kind
uint8 severity
float64 time_to_intersection         # earliest time of possible intersection after header.stamp [s]
float64 separation_lower_bound       # lower bound on the separation over the horizon [m] (0 if tubes overlap)
geometry_msgs/Vector3 escape_direction   # suggested unit escape direction for the agent, ENU
