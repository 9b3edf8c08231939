# Scale: twenty agents patrol a 2 km x 1 km area with a single crossing light aircraft. Use --single-process
# (all nodes composed in one process) on small machines.
schema_version: 1
name: large_area
description: 20 agents over 2 km x 1 km, one crossing aircraft
origin: {lat: 52.4600, lon: 5.5200, alt: 0.0}
duration: 300.0
real_time_factor: 1.0
seed: 4
area:
  polygon: [[-1000, -1500], [1000, -1500], [1000, -500], [-1000, -500]]
  obstacles:
    - {name: mast, kind: tower, footprint: [[-10, -1010], [10, -1010], [10, -990], [-10, -990]], height: 60.0}
  sensor_range: 60.0
  orientation_deg: 90.0
  decay_time: 400.0
  patrol_altitude: 35.0
agents:
  count: 20
  start_line: [[-950, -1490], [950, -1490]]
traffic:
  flights:
    - {kind: crossing, start_time: 30.0, category: light, icao: 0x484F6B, callsign: PHVMA,
       start: [-3000, -2500, 250], course_deg: 45.0, duration: 150.0}
safety:
  # The Hummingbird's tracking-error bound has no valid certificate (uas-certify: not_certified, docs/
  # reachability.md): the reach layer runs with the hand-set bound and says UNCERTIFIED.
  uncertified: true
