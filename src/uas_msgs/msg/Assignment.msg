# The planner's assignment for one agent (/uavN/assignment, transient_local): an ordered path of waypoints.
std_msgs/Header header               # frame_id: "world"
uint32 agent_id
uint32 revision                      # plan revision; agents replace their path when it changes
Waypoint[] waypoints                 # ordered; empty = hold position
uint32[] corridor_ids                # corridors this path covers, in order
