"""A peer process for transport tests: serves SetCoverageArea (accepts iff sensor_range > 0) until SIGINT."""

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from uas_msgs.srv import SetCoverageArea


def handle(req: SetCoverageArea.Request, resp: SetCoverageArea.Response) -> SetCoverageArea.Response:
    resp.accepted = req.sensor_range > 0
    resp.reason = "" if resp.accepted else "sensor_range: must be > 0"
    resp.revision = len(req.obstacles)
    return resp


def main() -> None:
    rclpy.init()
    try:
        node = Node("coverage_service_peer")
        node.create_service(SetCoverageArea, "/peer/set_coverage_area", handle)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
