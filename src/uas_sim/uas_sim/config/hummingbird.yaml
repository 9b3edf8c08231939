# AscTec Hummingbird (the seed paper's airframe, refs [31, 32]). Units SI, body frame FLU (x fwd, y left, z up).
# Sources:
#   RotorPy, rotorpy/vehicles/hummingbird_params.py (Folk et al., UPenn): mass, inertia, arm length d = 0.17 m,
#   k_eta = 5.57e-6 N/(rad/s)^2, k_m = 1.36e-7 N m/(rad/s)^2, tau_m = 0.005 s, rotor_speed_min = 0.
#   UPenn MEAM 620 Hummingbird parameters (same lab): maxF = 2.5 m g, minF = 0.05 m g total thrust.
# Deviations from RotorPy, and why:
#   rotor_thrust_max: RotorPy's rotor_speed_max = 1500 rad/s gives k_eta*1500^2 = 12.5 N per rotor (thrust/weight
#     ~ 10), implausible for a 0.5 kg Hummingbird; we use MEAM 620's 2.5 m g total = 3.066 N per rotor.
#   rotor_configuration: the real Hummingbird is a "+" frame (as in Mellinger & Kumar, the seed's model source);
#     RotorPy places the same arm length in an "x". Only the allocation (and so moment limits) depends on it.
#   motor_time_constant: null keeps the simulator identical to the 12-state model that uas_reach analyses; set it to
#     RotorPy's 0.005 to add first-order rotor lag.
# Flight envelope (project choice for patrol flight; consumed by uas_controller's potential-field controller).
vehicle:
  name: hummingbird
  mass: 0.5                        # kg
  inertia: [3.65e-3, 3.68e-3, 7.03e-3]   # kg m^2, principal axes (Ixx, Iyy, Izz)
  arm_length: 0.17                 # m
  rotor_configuration: "+"
  rotor_directions: [1, -1, 1, -1] # sign of reaction moment about +z, rotors 1..4
  yaw_moment_coefficient: 0.024417 # m, k_m / k_eta = 1.36e-7 / 5.57e-6
  rotor_thrust_min: 0.0            # N
  rotor_thrust_max: 3.0656         # N, = 2.5 * 0.5 * 9.81 / 4
  motor_time_constant: null        # s
  gravity: 9.81                    # m/s^2
  max_speed: 5.0                   # m/s
  max_accel: 3.0                   # m/s^2
  max_climb_rate: 2.0              # m/s
  max_descent_rate: 1.5            # m/s
  max_tilt: 0.6109                 # rad (35 deg)
