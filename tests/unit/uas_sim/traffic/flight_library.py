"""The flight library the flight and prediction tests share (not a test module): two runways and one flight of
every kind, categories spread over the performance table."""

from uas_sim.traffic.flights import FlightSpec, Runway
from uas_sim.traffic.track import EmitterCategory as C

RUNWAYS = {
    "27": Runway("27", (1000.0, 200.0, 50.0), 270.0, 3000.0),
    "09": Runway("09", (-2000.0, 200.0, 50.0), 90.0, 3000.0),
}

SPECS = [
    FlightSpec("departure", runway="27", category=C.LARGE),
    FlightSpec("departure", runway="09", category=C.LIGHT),
    FlightSpec("departure", runway="27", category=C.HEAVY),
    FlightSpec("approach", runway="27", category=C.LARGE),
    FlightSpec("approach", runway="09", category=C.SMALL, glide_deg=3.5),
    FlightSpec("pattern", runway="27", category=C.LIGHT, circuits=2, final_distance=1500, aim_distance=150),
    FlightSpec("pattern", runway="09", category=C.LIGHT, left_hand=False, final_distance=1800, aim_distance=150),
    FlightSpec("crossing", category=C.LIGHT, start=(-8000, 3000, 600), course_deg=100, duration=400),
    FlightSpec(
        "helicopter",
        category=C.ROTORCRAFT,
        start=(0, -500, 50),
        waypoints=((2000, 2000), (4000, 0), (0, -3000)),
    ),
]
