# Ground truth from a simulation backend on /sim/truth (uas_sim/truth.py): each agent node with a simulated vehicle
# publishes its own at its state rate; the traffic node publishes its scripted aircraft at its rate. Never published
# for a real vehicle (MAVLink backend) nor for replayed or live traffic. The run report computes its safety metrics
# from it when it covers the run (uas_bringup/report.py).
uint8 KIND_AGENT=0
uint8 KIND_AIRCRAFT=1

std_msgs/Header header                # stamp: sim time the truth refers to; frame_id: "world"
uint8 kind                            # of every body in this message
bool complete                         # true when these are all the bodies of this kind the publisher knows of
                                      # (traffic: false when a replay or live source also feeds the picture)
TruthBody[] bodies                    # aircraft: the flights in the air or on the ground now (none: none)
