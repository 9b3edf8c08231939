"""A minimal Foxglove WebSocket client for tests (what Foxglove's app does on connect): read serverInfo and
advertise, subscribe to channels, collect message-data and time frames. Written from the protocol description
(foxglove ws-protocol / foxglove-sdk): JSON text frames, binary frames opcode 1 = message data (uint32
subscription id, uint64 log time ns, payload), opcode 2 = time (uint64 ns); subprotocol foxglove.sdk.v1."""

from __future__ import annotations

import json
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"


@dataclass(frozen=True)
class Frame:
    subscription: int
    log_time_ns: int
    payload: bytes


class FoxgloveClient:
    """`with FoxgloveClient(url) as c:` connects; a reader thread collects what the server sends (lists are
    appended atomically)."""

    def __init__(self, url: str) -> None:
        self._connection = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=5.0)
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}     # topic -> advertised channel
        self.frames: list[Frame] = []
        self.times: list[int] = []
        self._sub_ids: dict[int, str] = {}      # subscription id -> topic
        self._reader = threading.Thread(target=self._read, daemon=True)

    def __enter__(self) -> FoxgloveClient:
        self.ws = self._connection.__enter__()
        self._reader.start()
        return self

    def __exit__(self, *exc) -> None:
        self._connection.__exit__(*exc)
        self._reader.join(timeout=5.0)

    def _read(self) -> None:
        try:
            while True:
                data = self.ws.recv()
                if isinstance(data, str):
                    msg = json.loads(data)
                    if msg["op"] == "serverInfo":
                        self.server_info = msg
                    elif msg["op"] == "advertise":
                        self.channels.update({c["topic"]: c for c in msg["channels"]})
                elif data[0] == 1:
                    sub, t = struct.unpack_from("<IQ", data, 1)
                    self.frames.append(Frame(sub, t, bytes(data[13:])))
                elif data[0] == 2:
                    self.times.append(struct.unpack_from("<Q", data, 1)[0])
        except ConnectionClosed:
            return

    def subscribe(self, topic: str, sub_id: int) -> None:
        self._sub_ids[sub_id] = topic
        self.ws.send(json.dumps({"op": "subscribe",
                                 "subscriptions": [{"id": sub_id, "channelId": self.channels[topic]["id"]}]}))

    def frames_of(self, topic: str) -> list[Frame]:
        return [f for f in list(self.frames) if self._sub_ids.get(f.subscription) == topic]

    def wait(self, predicate: Callable[[], bool], timeout: float = 5.0, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f"Foxglove client: timed out waiting for {what}")
            time.sleep(0.01)
