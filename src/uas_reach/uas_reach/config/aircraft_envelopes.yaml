# Conservative kinematic envelopes of piloted aircraft per MAVLink ADSB_EMITTER_TYPE (uas_msgs/TrafficTrack EMITTER_*),
# used by uas_reach.models.aircraft_tube. Units SI: speeds [m/s], accelerations [m/s^2].
# max_accel bounds the horizontal acceleration (turn g*tan(bank) plus along-track); the reach layer uses it per axis.
# Values are deliberately above typical performance (steep turns up to ~45 deg bank; see docs/reachability.md) and
# are checked against uas_sim's traffic performance table in tests/unit/uas_reach/test_models.py.
schema_version: 1
radar_min_position_bound: [50.0, 50.0, 30.0]   # m, least error bound assumed for radar-only (GBSAA) tracks
radar_min_velocity_bound: [10.0, 10.0, 5.0]    # m/s
categories:
  default:  {max_speed: 300.0, max_accel: 15.0, max_vertical_accel: 5.0, max_climb: 30.0, max_descent: 40.0}
  0:        {max_speed: 300.0, max_accel: 15.0, max_vertical_accel: 5.0, max_climb: 30.0, max_descent: 40.0}
  1:        {max_speed: 90.0, max_accel: 9.0, max_vertical_accel: 3.0, max_climb: 8.0, max_descent: 10.0}
  2:        {max_speed: 190.0, max_accel: 8.0, max_vertical_accel: 3.0, max_climb: 25.0, max_descent: 20.0}
  3:        {max_speed: 190.0, max_accel: 7.0, max_vertical_accel: 3.0, max_climb: 25.0, max_descent: 20.0}
  4:        {max_speed: 190.0, max_accel: 7.0, max_vertical_accel: 3.0, max_climb: 25.0, max_descent: 20.0}
  5:        {max_speed: 190.0, max_accel: 7.0, max_vertical_accel: 3.0, max_climb: 25.0, max_descent: 20.0}
  6:        {max_speed: 300.0, max_accel: 60.0, max_vertical_accel: 30.0, max_climb: 100.0, max_descent: 100.0}
  7:        {max_speed: 85.0, max_accel: 6.0, max_vertical_accel: 4.0, max_climb: 12.0, max_descent: 12.0}
  9:        {max_speed: 80.0, max_accel: 8.0, max_vertical_accel: 3.0, max_climb: 8.0, max_descent: 10.0}
  10:       {max_speed: 30.0, max_accel: 1.0, max_vertical_accel: 1.0, max_climb: 5.0, max_descent: 5.0}
  11:       {max_speed: 30.0, max_accel: 5.0, max_vertical_accel: 10.0, max_climb: 10.0, max_descent: 60.0}
  12:       {max_speed: 50.0, max_accel: 6.0, max_vertical_accel: 3.0, max_climb: 6.0, max_descent: 8.0}
  14:       {max_speed: 60.0, max_accel: 10.0, max_vertical_accel: 5.0, max_climb: 10.0, max_descent: 10.0}
