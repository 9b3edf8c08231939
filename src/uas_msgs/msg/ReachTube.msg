# Reachable tube of one agent or aircraft over the prediction horizon (/reach/tubes): a sequence of
# time-interval sets; set k encloses every reachable state for t in [t_start[k], t_end[k]].
uint8 OWNER_AGENT=0
uint8 OWNER_AIRCRAFT=1
std_msgs/Header header               # stamp: time the tube was computed from; frame_id: "world"
uint32 owner_id                      # agent id or track id
uint8 owner_kind
builtin_interfaces/Time[] t_start
builtin_interfaces/Time[] t_end
Zonotope[] sets                      # one per interval, same length as t_start
bool conservative_fallback           # true: grown cached tube (this period's computation did not finish)
