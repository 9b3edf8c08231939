# A busy hour compressed into five minutes: departures and arrivals on both runway directions, a traffic-pattern
# circuit, a crossing light aircraft and two helicopters (one without ADS-B), around six patrolling agents.
schema_version: 1
name: busy_airport
description: 6 agents, 7 piloted aircraft of mixed kinds and categories
origin: {lat: 52.4600, lon: 5.5200, alt: 0.0}
duration: 300.0
real_time_factor: 1.0
seed: 3
area:
  polygon: [[-500, -800], [500, -800], [500, -300], [-500, -300]]
  obstacles:
    - {name: tower, kind: tower, footprint: [[142, -408], [158, -408], [158, -392], [142, -392]], height: 40.0}
    - {name: hangar_west, kind: hangar, footprint: [[-290, -400], [-210, -400], [-210, -360], [-290, -360]], height: 18.0}
    - {name: hangar_east, kind: hangar, footprint: [[-150, -400], [-90, -400], [-90, -360], [-150, -360]], height: 15.0}
    - {name: fuel_farm, kind: other, footprint: [[300, -700], [360, -700], [360, -650], [300, -650]], height: 10.0}
  sensor_range: 50.0
  orientation_deg: 90.0
  decay_time: 300.0
  patrol_altitude: 30.0
agents:
  count: 6
  start_line: [[-450, -790], [450, -790]]
traffic:
  runways:
    - {name: "09", threshold: [-1000, 0, 0], course_deg: 90.0, length: 2000.0}
    - {name: "27", threshold: [1000, 0, 0], course_deg: 270.0, length: 2000.0}
  flights:
    - {kind: departure, runway: "27", start_time: 10.0, category: large, icao: 0x4CA2D1, callsign: EIN12A}
    - {kind: approach, runway: "09", start_time: 0.0, category: small, icao: 0x3C6589, callsign: DLH4EP}
    - {kind: pattern, runway: "09", start_time: 30.0, category: light, icao: 0x4B1812, callsign: HBPCE}
    - {kind: crossing, start_time: 60.0, category: light, icao: 0x484F6B, callsign: PHVMA,
       start: [-3000, -1500, 300], course_deg: 60.0, duration: 120.0}
    - {kind: departure, runway: "09", start_time: 150.0, category: small, icao: 0x4CA7F0, callsign: EXS77B}
    - {kind: helicopter, start_time: 20.0, category: rotorcraft, cooperative: false, callsign: "",
       start: [-1200, -900, 0], waypoints: [[1200, -300]], height: 70.0}
    - {kind: helicopter, start_time: 120.0, category: rotorcraft, icao: 0x3C4DD2, callsign: CHX33,
       start: [1500, -1200, 0], waypoints: [[0, -550], [-1500, -200]], height: 90.0}
safety:
  # The Hummingbird's tracking-error bound has no valid certificate (uas-certify: not_certified, docs/
  # reachability.md): the reach layer runs with the hand-set bound and says UNCERTIFIED.
  uncertified: true
