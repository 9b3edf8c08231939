# State of one agent (an autonomous quadrotor), published by its agent node at a fixed rate on /uavN/state.
# Frame: world ENU (x east, y north, z up) on the scenario's local tangent plane. Units SI.

# Behavioural modes of the agent's timed mode machine (uas_controller/modes.py).
uint8 MODE_IDLE=0             # on the ground, motors idle
uint8 MODE_TAKEOFF=1          # climbing to patrol altitude
uint8 MODE_PATROL=2           # following the planner's assignment (potential-field controller)
uint8 MODE_EMERGENCY_AVOID=3  # tube-collision alert / aircraft inside well clear: maximum escape, carrot frozen
uint8 MODE_RETURN=4           # flying back to the home position
uint8 MODE_LAND=5             # descending to land
uint8 MODE_DISABLED=6         # fault, low battery or lost link: hold or land per configuration

uint8 HEALTH_OK=0
uint8 HEALTH_DEGRADED=1       # e.g. stale neighbours, missing safety layer, low battery warning
uint8 HEALTH_FAULT=2          # vehicle backend fault (lost heartbeat, NaN state, ...)

std_msgs/Header header        # stamp: time of the state estimate; frame_id: "world"
uint32 agent_id
uint8 mode
string mode_cause             # cause of the last mode transition, e.g. "tube alert: aircraft 7 (NMAC)"
builtin_interfaces/Time mode_since   # time of the last mode transition

geometry_msgs/Point position          # p [m], ENU
geometry_msgs/Vector3 velocity        # v [m/s], ENU
geometry_msgs/Vector3 attitude        # (phi, theta, psi) = roll, pitch, yaw [rad], the seed's Euler angles in ENU
geometry_msgs/Vector3 body_rates      # Omega = (p, q, r) [rad/s], body frame
float64 thrust                        # last commanded total thrust F [N]
geometry_msgs/Vector3 moments         # last commanded (M1, M2, M3) [N m], body frame
geometry_msgs/Point carrot            # current moving target point x_gamma_a [m], ENU
float64 position_sigma                # 1-sigma uncertainty of the position estimate [m] (isotropic bound)
float64 velocity_sigma                # 1-sigma uncertainty of the velocity estimate [m/s]

float32 battery                       # state of charge in [0, 1]; NaN when unknown
uint8 health
string health_detail
uint32 plan_revision                  # revision of the Assignment being flown (0: none)
