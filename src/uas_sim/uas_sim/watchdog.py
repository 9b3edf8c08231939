"""A node's periodic publication that stops says why: a log line and a /diagnostics entry (issue #19, item 7).

Why: an agent whose /uavN/state stops (its executor blocked in a callback, or its sim clock no longer advancing)
cannot say so from the timers that stopped. A small thread of its own checks, on wall time, that the publishing
callback ran (`beat()`) within `stall_s`; when it did not, it logs once and publishes a /diagnostics status (level
ERROR, name "<node fqn>: <what>", message "<what> stalled ..." with the cause: sim time stuck, i.e. no /clock, or
sim time running while the callback did not, i.e. the executor blocked), and logs again when publication resumes.
It arms at the first beat (before the clock starts nothing is published, by design).
"""

from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from std_msgs.msg import Header

from uas_sim import qos

STALL_S = 5.0   # [s] wall: the agents' link_timeout (controller YAML) — by then the others have given it up too
CHECK_S = 0.5   # [s] wall between checks


class PublicationWatchdog:
    def __init__(self, node: Node, what: str, stall_s: float = STALL_S, check_s: float = CHECK_S) -> None:
        self._node, self._name, self._what = node, f"{node.get_fully_qualified_name()}: {what}", what
        self._stall_s, self._check_s = stall_s, check_s
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", qos.newest())
        self._lock = threading.Lock()
        self._wall: float | None = None   # monotonic time of the last beat
        self._sim = 0.0                   # node time [s] at the last beat
        self.stalls = 0
        self._stalled_since: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"watchdog {what}", daemon=True)
        self._thread.start()

    def _now(self) -> float:
        return self._node.get_clock().now().nanoseconds * 1e-9

    def beat(self) -> None:
        """The watched publication happened (call it from the publishing callback)."""
        with self._lock:
            self._wall, self._sim = time.monotonic(), self._now()
            stalled, self._stalled_since = self._stalled_since, None
        if stalled is not None:
            self._node.get_logger().warning(f"{self._what} resumed after {self._wall - stalled:.1f} s")

    def _run(self) -> None:
        while not self._stop.wait(self._check_s):
            with self._lock:
                if self._wall is None or self._stalled_since is not None:
                    continue
                silent = time.monotonic() - self._wall
                if silent <= self._stall_s:
                    continue
                self._stalled_since, sim_then = self._wall, self._sim
            self.stalls += 1
            sim_now = self._now()
            cause = (f"sim time stuck at {sim_now:.2f} s (no /clock)" if sim_now <= sim_then else
                     f"sim time ran {sim_now - sim_then:.1f} s but the callback did not (executor blocked)")
            text = f"{self._what} stalled for {silent:.1f} s: {cause}"
            self._node.get_logger().error(text)
            try:
                self._pub.publish(DiagnosticArray(header=Header(stamp=self._node.get_clock().now().to_msg()),
                                                  status=[DiagnosticStatus(
                    level=DiagnosticStatus.ERROR, name=self._name, message=text,
                    values=[KeyValue(key="publication_stalls", value=str(self.stalls))])]))
            except Exception:  # the node is being destroyed: nothing left to tell
                return

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
