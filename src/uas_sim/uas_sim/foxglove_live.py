"""Live view of a running system in Foxglove: a WebSocket server (foxglove-sdk) that the recorder feeds beside
its MCAP file (core: no rclpy).

Why a second sink of the recorder instead of its own node: it needs exactly what the recorder already has — every
topic of the graph, subscribed raw with matching QoS, plus each type's ros2msg definition — so a live view shows
the same channels, schemas and CDR bytes as the recording, and one Foxglove layout serves both.
Bound to 127.0.0.1 unless the user names another host. The server has the Time capability: the recorder
broadcasts its node clock (sim time), so Foxglove's timeline follows simulated, not wall, time.
Open it in Foxglove with "Open connection" -> Foxglove WebSocket -> ws://127.0.0.1:<port>.
"""

from __future__ import annotations

from .recording import MESSAGE_ENCODING, SCHEMA_ENCODING

DEFAULT_PORT = 8765  # Foxglove's default WebSocket port


class FoxgloveLive:
    """One Foxglove WebSocket server with one channel per recorded topic. `port=0` picks a free port."""

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, name: str = "uas") -> None:
        import foxglove  # imported here: only a live view needs the SDK

        if not 0 <= port <= 65535:
            raise ValueError(f"foxglove_port: must be 0..65535, got {port}")
        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._server = foxglove.start_server(name=name, host=host, port=port, context=self._context,
                                             capabilities=[foxglove.Capability.Time])
        self.host = host
        self._channels: dict[str, object] = {}
        self.message_count = 0
        self._closed = False

    @property
    def port(self) -> int:
        return int(self._server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def add_channel(self, topic: str, type_name: str, definition: str) -> None:
        """Advertise `topic` (once) with its type's ros2msg `definition` (the one the MCAP file registered,
        McapRecorder.definitions) to every client."""
        if topic in self._channels or self._closed:
            return
        schema = self._foxglove.Schema(name=type_name, encoding=SCHEMA_ENCODING, data=definition.encode())
        self._channels[topic] = self._foxglove.Channel(topic, schema=schema, message_encoding=MESSAGE_ENCODING,
                                                       context=self._context)

    def has_channel(self, topic: str) -> bool:
        return topic in self._channels

    def write(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Send one CDR message to the clients subscribed to `topic` (dropped when nobody is)."""
        if self._closed:
            return
        self._channels[topic].log(bytes(data), log_time=int(log_time_ns))
        self.message_count += 1

    def broadcast_time(self, time_ns: int) -> None:
        """Tell clients the current (sim) time."""
        if not self._closed and time_ns > 0:
            self._server.broadcast_time(int(time_ns))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._server.stop()
