# One waypoint of an agent's assigned path.
geometry_msgs/Point position         # [m] ENU (z = altitude above ground)
float64 speed                        # desired ground speed towards this waypoint [m/s]
int32 corridor_id                    # corridor this leg covers, -1 for a transit leg
