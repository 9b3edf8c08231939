# Gains of uas_sim.tracking.FlatnessTracker (seed equation (1)), tuned for the Hummingbird (hummingbird.yaml).
# Designed as decoupled second-order loops s^2 + kd s + kp: position xy wn = 2.5 rad/s, zeta = 0.9;
# altitude wn = 3.5 rad/s, zeta = 1.0; attitude roll/pitch wn = 20 rad/s, zeta = 0.8; yaw wn = 8 rad/s, zeta = 1.0.
# The inner loop is ~8x faster than the outer one, so the cascade behaves like the flat PD of equation (1).
tracking:
  kp_xy: 6.25                  # 1/s^2
  kd_xy: 4.5                   # 1/s
  kp_z: 12.25                  # 1/s^2
  kd_z: 7.0                    # 1/s
  k_att: [400.0, 400.0, 64.0]  # 1/s^2 (roll, pitch, yaw)
  k_rate: [32.0, 32.0, 16.0]   # 1/s
