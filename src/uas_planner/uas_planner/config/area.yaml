# Default mission (the launcher's area_yaml schema): an airport-like apron 1200 m x 800 m in local ENU [m] with four
# static obstacles. Vertices (x, y); rings are not closed.
polygon: [[0, 0], [1200, 0], [1200, 800], [0, 800]]
obstacles:
  - {name: tower, kind: tower, footprint: [[560, 380], [600, 380], [600, 420], [560, 420]], height: 40.0}
  - {name: hangar_a, kind: hangar, footprint: [[150, 600], [300, 600], [300, 700], [150, 700]], height: 18.0}
  - {name: hangar_b, kind: hangar, footprint: [[850, 560], [1050, 600], [1030, 700], [830, 660]], height: 15.0}
  - {name: terminal, kind: other, footprint: [[300, 120], [700, 120], [700, 220], [300, 220]], height: 20.0}
sensor_range: 20.0
orientation_deg: 90.0
decay_time: 600.0
patrol_altitude: 30.0
