# One patrol corridor of the decomposed coverage area (seed, Table 1): a strip of width = sensor range.
uint8 STATUS_UNCOVERED=0     # never covered
uint8 STATUS_COVERED=1       # covered, decay deadline in the future
uint8 STATUS_DECAYED=2       # coverage has decayed: needs a visit
uint8 STATUS_BLOCKED=3       # inside a keep-out volume: not assigned

uint32 corridor_id
geometry_msgs/Point start            # first end point (waypoint) [m] ENU, z = patrol altitude
geometry_msgs/Point end              # second end point (waypoint) [m] ENU
float64 width                        # [m] (= sensor range)
float64 orientation_deg              # direction of the corridor axis, degrees counter-clockwise from east
builtin_interfaces/Time last_covered # zero when never covered
builtin_interfaces/Time decay_deadline   # last_covered + decay time; zero when never covered
int32 assigned_agent                 # agent id, -1 when unassigned
uint8 status
