# The simulated truth of one body (an agent's simulated vehicle or a scripted aircraft; the kind is its SimTruth's):
# for evaluation, never for control. Frame: world ENU on the scenario's local tangent plane. Units SI.
uint32 id                             # agents: agent_id; aircraft: index of the flight in the scenario's traffic
geometry_msgs/Point position          # p [m], ENU (no estimate noise)
geometry_msgs/Vector3 velocity        # v [m/s], ENU
bool on_ground                        # aircraft: on the runway or taxiing (flight model); agents: false (their
                                      # height says whether they are airborne, as in the campaign)
