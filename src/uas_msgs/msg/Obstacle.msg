# A static obstacle (control tower, hangar, ...) as a vertical prism: footprint polygon in ENU, from the ground up.
uint8 KIND_OTHER=0
uint8 KIND_TOWER=1
uint8 KIND_HANGAR=2
uint8 KIND_KEEP_OUT=3        # dynamic keep-out volume (e.g. around a piloted aircraft's predicted path)
string name
uint8 kind
geometry_msgs/Polygon footprint       # vertices (x, y) [m] ENU, z ignored; simple polygon, not closed
float64 height                        # top of the prism above the ground [m]
