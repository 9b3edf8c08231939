# One piloted-aircraft track as seen by the traffic node (fused ADS-B / GBSAA radar / MAVLink ADSB_VEHICLE).
# Frame: world ENU on the scenario's local tangent plane. Units SI.

uint8 SOURCE_SIMULATED=0   # scripted truth (tests only)
uint8 SOURCE_ADSB=1        # ADS-B (1090ES / UAT), from a receiver or a recording
uint8 SOURCE_RADAR=2       # ground-based sense-and-avoid radar (GBSAA): no identity
uint8 SOURCE_MAVLINK=3     # MAVLink ADSB_VEHICLE from an autopilot / receiver
uint8 SOURCE_FUSED=4       # radar plots associated with an ADS-B track

# Emitter categories: the MAVLink ADSB_EMITTER_TYPE numbering.
uint8 EMITTER_NO_INFO=0
uint8 EMITTER_LIGHT=1
uint8 EMITTER_SMALL=2
uint8 EMITTER_LARGE=3
uint8 EMITTER_HIGH_VORTEX_LARGE=4
uint8 EMITTER_HEAVY=5
uint8 EMITTER_HIGHLY_MANEUVERABLE=6
uint8 EMITTER_ROTORCRAFT=7
uint8 EMITTER_GLIDER=9
uint8 EMITTER_LIGHTER_AIR=10
uint8 EMITTER_PARACHUTE=11
uint8 EMITTER_ULTRA_LIGHT=12
uint8 EMITTER_UAV=14
uint8 EMITTER_SPACE=15

uint32 track_id                       # stable id assigned by the track manager
uint32 icao_address                   # 24-bit ICAO address; valid only when icao_known
bool icao_known
string callsign                       # empty when unknown
uint8 source
bool cooperative                      # true: the aircraft broadcasts ADS-B
uint8 emitter_category
bool on_ground

# position, velocity, sigmas and bounds are coasted to the picture's header stamp (TrafficTracks): read them at
# that time, not at last_update
geometry_msgs/Point position          # [m], ENU
geometry_msgs/Vector3 velocity        # [m/s], ENU
geometry_msgs/Vector3 position_sigma  # 1-sigma per ENU axis [m], grown while coasting
geometry_msgs/Vector3 velocity_sigma  # 1-sigma per ENU axis [m/s]
geometry_msgs/Vector3 position_bound  # declared hard bound of the position error per ENU axis [m] (reach layer uses this)
geometry_msgs/Vector3 velocity_bound  # declared hard bound of the velocity error per ENU axis [m/s]
builtin_interfaces/Time last_update   # time of the last sensor report that updated this track (its freshness)
