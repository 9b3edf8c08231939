# The shared corridor map owned by the planner (/planner/corridors, transient_local: late joiners get it).
std_msgs/Header header               # frame_id: "world"
uint32 revision                      # increases on every re-decomposition or assignment change
geometry_msgs/Polygon area           # coverage area exterior [m] ENU (z ignored)
Obstacle[] obstacles                 # static obstacles (holes / keep-out prisms)
Obstacle[] keep_out                  # current dynamic keep-out volumes around piloted aircraft
float64 sensor_range                 # [m]
float64 orientation_deg              # corridor reference orientation, degrees counter-clockwise from east
float64 decay_time                   # coverage decay (refresh) time [s]
float64 patrol_altitude              # [m] above ground
Corridor[] corridors
