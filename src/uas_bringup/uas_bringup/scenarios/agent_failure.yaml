# The airport scenario with a fault: agent 2's process is killed at t = 60 s. The planner must notice within about a
# second and hand its corridors to the others; the reach layer keeps its last tube until it is no longer needed.
schema_version: 1
name: agent_failure
description: airport field, 4 agents, agent 2 killed at 60 s, one ADS-B departure
origin: {lat: 52.4600, lon: 5.5200, alt: 0.0}
duration: 150.0
real_time_factor: 1.0
seed: 2
area:
  polygon: [[-400, -700], [400, -700], [400, -300], [-400, -300]]
  obstacles:
    - {name: tower, kind: tower, footprint: [[142, -408], [158, -408], [158, -392], [142, -392]], height: 40.0}
  sensor_range: 50.0
  orientation_deg: 0.0
  decay_time: 240.0
  patrol_altitude: 30.0
agents:
  count: 4
  start_line: [[-300, -690], [300, -690]]
traffic:
  runways:
    - {name: "27", threshold: [1000, 0, 0], course_deg: 270.0, length: 2000.0}
  flights:
    - {kind: departure, runway: "27", start_time: 30.0, category: small, icao: 0x4CA2D1, callsign: EXS41K}
faults:
  - {at: 60.0, kill: agent, id: 2}
safety:
  # The Hummingbird's tracking-error bound has no valid certificate (uas-certify: not_certified, docs/
  # reachability.md): the reach layer runs with the hand-set bound and says UNCERTIFIED.
  uncertified: true
