# Default coverage area: an airport-like apron 1200 m x 800 m in local ENU [m], with four static obstacles
# (control tower, two hangars, terminal). Vertices (x, y); rings are not closed.
boundary: [[0, 0], [1200, 0], [1200, 800], [0, 800]]
obstacles:
  - [[560, 380], [600, 380], [600, 420], [560, 420]]        # control tower
  - [[150, 600], [300, 600], [300, 700], [150, 700]]        # hangar A
  - [[850, 560], [1050, 600], [1030, 700], [830, 660]]      # hangar B (rotated)
  - [[300, 120], [700, 120], [700, 220], [300, 220]]        # terminal
