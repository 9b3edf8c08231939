# Formation transit (issue #22): eight agents launch from a site 2 km south of the coverage area, fly there in a
# wedge (virtual structure at 4.5 m/s, 90 % of the Hummingbird's 5 m/s) and are released to their corridors at the
# gate; agent 3's process is killed half-way, the other seven close up into a seven-slot wedge. No piloted traffic:
# the run isolates the formation (emergency avoidance pre-empting it is shown in tests/unit/uas_controller).
# Figures: bench/formation_transit.py (README "Formation transit").
schema_version: 1
name: formation_transit
description: 8 agents, 2 km transit in a wedge, agent 3 killed half-way
origin: {lat: 52.4600, lon: 5.5200, alt: 0.0}
duration: 560.0
real_time_factor: 1.0
seed: 22
area:
  polygon: [[-300, 2000], [300, 2000], [300, 2400], [-300, 2400]]
  sensor_range: 50.0
  orientation_deg: 0.0
  decay_time: 300.0
  patrol_altitude: 30.0
agents:
  count: 8
  start_line: [[-70, 0], [70, 0]]
formation:
  shape: wedge
  spacing: 40.0
  reference: virtual
  speed: 4.5
  gate: [0, 2000]
faults:
  - {at: 250.0, kill: agent, id: 3}
safety:
  # The Hummingbird's tracking-error bound has no valid certificate (uas-certify: not_certified, docs/
  # reachability.md): the reach layer runs with the hand-set bound and says UNCERTIFIED.
  uncertified: true
