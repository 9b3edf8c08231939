"""The ROS environment every process of the project runs with (core: no rclpy).

Why: default DDS discovery multicasts on the machine's real network interface. Every test, benchmark, example and
default launch must keep discovery on loopback, use its own domain, and load the Fast DDS profile that removes the
first-discovery stall. One function builds that environment so the launcher and the tests cannot drift apart.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from importlib.resources import files

DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT")


def fastdds_profile_path() -> str:
    """Path of the packaged Fast DDS participant profile."""
    return str(files("uas_sim") / "config" / "fastdds.xml")


def ros_environment(
    domain_id: int,
    discovery_range: str = "LOCALHOST",
    base: Mapping[str, str] | None = None,
    static_peers: str | None = None,
) -> dict[str, str]:
    """Environment for a ROS process: discovery range, domain id, Fast DDS profile.

    `discovery_range` other than LOCALHOST is only for network-namespace test hosts or a real deployment.
    """
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f"discovery_range: must be one of {DISCOVERY_RANGES}, got {discovery_range!r}")
    if not 0 <= int(domain_id) <= 232:
        raise ValueError(f"domain_id: must be in [0, 232], got {domain_id}")
    env = dict(os.environ if base is None else base)
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated; would fight ROS_AUTOMATIC_DISCOVERY_RANGE
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", fastdds_profile_path())
    env.setdefault("PYTHONUNBUFFERED", "1")
    if static_peers:
        env["ROS_STATIC_PEERS"] = static_peers
    return env
