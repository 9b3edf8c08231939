"""mavlink_vehicle.py against a scripted autopilot written with pymavlink, on loopback (the test plays the autopilot).

Sockets bind 127.0.0.1 on ephemeral ports and are always closed (fixture teardown). Waits are bounded polls.
"""

import math
import threading
import time

import numpy as np
import pytest
from pymavlink import mavutil

from uas_sim import frames
from uas_sim.mavlink_vehicle import MavlinkVehicle
from uas_sim.tracking import Reference
from uas_sim.vehicle import make_vehicle

MAV = mavutil.mavlink
ENU_ATTITUDE = (0.1, -0.2, 0.7)  # phi, theta, psi [rad]
FLU_RATES = (0.05, -0.1, 0.3)  # p, q, r [rad/s]


class ScriptedAutopilot:
    """A PX4-like peer: listens on udpin, then sends HEARTBEAT (10 Hz) and LOCAL_POSITION_NED + ATTITUDE (50 Hz)."""

    def __init__(self):
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=1, source_component=1)
        self.port = self.conn.port.getsockname()[1]
        self.heartbeat = True
        self.pos_ned = (10.0, 20.0, -5.0)
        self.vel_ned = (1.0, -2.0, 0.5)
        self.received = []
        self.commands = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        t0, k = time.monotonic(), 0
        roll, pitch, yaw = frames.attitude_to_mavlink(*ENU_ATTITUDE)
        rates = frames.body_rates_frd_to_flu(FLU_RATES)  # self-inverse
        while not self._stop.is_set():
            while (m := self.conn.recv_match(blocking=False)) is not None:
                if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                    self.received.append(m)
                elif m.get_type() == "COMMAND_LONG":
                    self.commands.append(m)
            if self.conn.clients:  # the vehicle has spoken: we know where to send
                ms = 1000 + int((time.monotonic() - t0) * 1000)  # the autopilot booted 1 s earlier
                if self.heartbeat and k % 5 == 0:
                    self.conn.mav.heartbeat_send(
                        MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_PX4, 0, 0, MAV.MAV_STATE_ACTIVE
                    )
                self.conn.mav.local_position_ned_send(ms, *self.pos_ned, *self.vel_ned)
                self.conn.mav.attitude_send(ms, roll, pitch, yaw, *rates)
                k += 1
            time.sleep(0.02)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.conn.close()


@pytest.fixture
def autopilot():
    peer = ScriptedAutopilot()
    try:
        yield peer
    finally:
        peer.close()


@pytest.fixture
def vehicle(autopilot):
    v = MavlinkVehicle(url=f"udpout:127.0.0.1:{autopilot.port}", heartbeat_timeout=3.0, heartbeat_lost_after=1.0)
    try:
        yield v
    finally:
        v.shutdown()


def poll_until(vehicle, condition, timeout=3.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        vehicle.step(0.01)
        if condition():
            return True
        time.sleep(0.01)
    return False


def test_connects_and_reads_the_state_in_enu(vehicle, autopilot):
    assert (vehicle.target_system, vehicle.target_component) == (1, 1)
    assert poll_until(vehicle, vehicle.healthy), vehicle.fault()
    s = vehicle.state()
    np.testing.assert_allclose(s.pos, [20.0, 10.0, 5.0], atol=1e-5)  # NED (10, 20, -5) -> ENU
    np.testing.assert_allclose(s.vel, [-2.0, 1.0, -0.5], atol=1e-6)
    np.testing.assert_allclose(s.euler, ENU_ATTITUDE, atol=1e-6)  # float32 on the wire
    np.testing.assert_allclose(s.omega, FLU_RATES, atol=1e-6)
    assert s.t > 0 and np.all(np.isnan(s.u))
    assert poll_until(vehicle, lambda: len(autopilot.commands) >= 2)
    assert {int(c.param1) for c in autopilot.commands} == {
        MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        MAV.MAVLINK_MSG_ID_ATTITUDE,
    }


def test_streams_setpoints_converted_to_ned(vehicle, autopilot):
    ref = Reference(pos=[1.0, 2.0, 3.0], vel=[0.1, 0.2, 0.3], acc=[0.0, -0.5, 1.0], yaw=0.25, yaw_rate=0.1)
    vehicle.send_reference(ref)
    assert poll_until(vehicle, lambda: len(autopilot.received) >= 5), "setpoints are re-sent at setpoint_rate"
    m = autopilot.received[-1]
    assert (m.target_system, m.target_component, m.coordinate_frame) == (1, 1, MAV.MAV_FRAME_LOCAL_NED)
    assert m.type_mask == 0
    np.testing.assert_allclose([m.x, m.y, m.z], [2.0, 1.0, -3.0])
    np.testing.assert_allclose([m.vx, m.vy, m.vz], [0.2, 0.1, -0.3], atol=1e-7)
    np.testing.assert_allclose([m.afx, m.afy, m.afz], [-0.5, 0.0, -1.0])
    assert m.yaw == pytest.approx(math.pi / 2 - 0.25, abs=1e-6) and m.yaw_rate == pytest.approx(-0.1, abs=1e-7)


def test_lost_heartbeat_is_a_latched_fault(vehicle, autopilot):
    assert poll_until(vehicle, vehicle.healthy), vehicle.fault()
    before = vehicle.state()
    autopilot.heartbeat = False
    assert poll_until(vehicle, lambda: not vehicle.healthy(), timeout=4.0)
    assert "heartbeat lost" in vehicle.fault()
    autopilot.heartbeat = True
    time.sleep(0.3)
    vehicle.step(0.01)
    assert "heartbeat lost" in vehicle.fault()  # latched
    np.testing.assert_allclose(vehicle.state().pos, before.pos, atol=1e-5)


def test_non_finite_messages_are_rejected_and_counted(vehicle, autopilot):
    assert poll_until(vehicle, vehicle.healthy), vehicle.fault()
    autopilot.pos_ned = (math.nan, 0.0, 0.0)
    assert poll_until(vehicle, lambda: vehicle.rejected["LOCAL_POSITION_NED: non-finite"] > 0)
    assert np.all(np.isfinite(vehicle.state().x)) and vehicle.state().pos[0] == pytest.approx(20.0)


def test_no_autopilot_times_out_and_closes(autopilot):
    silent = mavutil.mavlink_connection("udpin:127.0.0.1:0")  # a bound port where nobody answers
    port = silent.port.getsockname()[1]
    try:
        t0 = time.monotonic()
        with pytest.raises(TimeoutError, match="no autopilot HEARTBEAT"):
            MavlinkVehicle(url=f"udpout:127.0.0.1:{port}", heartbeat_timeout=0.3)
        assert time.monotonic() - t0 < 2.0
    finally:
        silent.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"url": "tcp:127.0.0.1:5760"}, r"^mavlink\.url: must start with"),
        ({"url": "udpin:127.0.0.1"}, r"^mavlink\.url: UDP urls"),
        ({"url": "udpin:127.0.0.1:0", "setpoint_rate": 0}, r"^mavlink\.setpoint_rate"),
    ],
)
def test_bad_configuration_is_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MavlinkVehicle(**kwargs)


def test_factory_builds_the_mavlink_backend(autopilot):
    with make_vehicle("mavlink", url=f"udpout:127.0.0.1:{autopilot.port}", heartbeat_timeout=3.0) as v:
        assert isinstance(v, MavlinkVehicle) and v.target_system == 1
    assert v.fault() == "mavlink: shut down"
