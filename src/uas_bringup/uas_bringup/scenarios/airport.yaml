# The default scenario: five quadrotors patrol the field south of a regional airport's runway 09/27 while a
# business jet departs, a light aircraft lands and an uncooperative (radar-only) helicopter passes low south of the
# field (about 450 m from its southern edge: agents near that edge must give way).
schema_version: 1
name: airport
description: 5 agents, tower and two hangars, one ADS-B departure, one ADS-B landing, a radar-only helicopter
origin: {lat: 52.4600, lon: 5.5200, alt: 0.0}
duration: 180.0
real_time_factor: 1.0
seed: 1
area:
  polygon: [[-400, -700], [400, -700], [400, -300], [-400, -300]]
  obstacles:
    - {name: tower, kind: tower, footprint: [[142, -408], [158, -408], [158, -392], [142, -392]], height: 40.0}
    - {name: hangar_west, kind: hangar, footprint: [[-290, -400], [-210, -400], [-210, -360], [-290, -360]], height: 18.0}
    - {name: hangar_east, kind: hangar, footprint: [[-150, -400], [-90, -400], [-90, -360], [-150, -360]], height: 15.0}
  sensor_range: 50.0
  orientation_deg: 0.0
  decay_time: 240.0
  patrol_altitude: 30.0
agents:
  vehicle: hummingbird
  backend: sim
  count: 5
  start_line: [[-300, -690], [300, -690]]
traffic:
  runways:
    - {name: "09", threshold: [-1000, 0, 0], course_deg: 90.0, length: 2000.0}
    - {name: "27", threshold: [1000, 0, 0], course_deg: 270.0, length: 2000.0}
  flights:
    - {kind: departure, runway: "27", start_time: 20.0, category: small, icao: 0x4CA2D1, callsign: EXS41K}
    - {kind: approach, runway: "09", start_time: 0.0, category: light, icao: 0x3C6589, callsign: DEMCA,
       final_distance: 6000.0}
    - {kind: helicopter, start_time: 5.0, category: rotorcraft, cooperative: false, callsign: "",
       start: [-1500, -1250, 0], waypoints: [[1500, -1150]], height: 70.0}
safety:
  # The Hummingbird's tracking-error bound has no valid certificate (uas-certify: not_certified, docs/
  # reachability.md): the reach layer runs with the hand-set bound and says UNCERTIFIED.
  uncertified: true
  agent_separation: 5.0
  well_clear: {horizontal: 610.0, vertical: 76.0}
  nmac: {horizontal: 152.0, vertical: 30.0}
nodes:
  traffic:
    # A modern electronically scanned GBSAA radar (1 s revisit, 10 m range / 0.3 deg elevation noise) instead of the
    # 4 s rotating default, and piloted traffic manoeuvring at most 0.8 g (GA and helicopters near the field): the
    # hard bounds of radar-only tracks then shrink from ~450 m to ~100 m (docs/traffic.md, "Declared bounds").
    radar_yaml: "{scan_period: 1.0, sigma_range: 10.0, sigma_elevation_deg: 0.3}"
    tracker_yaml: "{max_accel: 8.0}"
