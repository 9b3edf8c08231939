"""Multi-host run (issue #9, item 3): the system across three test hosts made with network namespaces
(uas_sim.netns.HostNetwork), host 2's link cut and restored.

    host 0: recorder, traffic, planner, reach (+ a probe that reports when every node is up)
    host 1: agents 0 and 1          host 2: agent 2

Every process runs on the wall clock (use_sim_time false, real time): the hosts share this machine's clock as real
hosts share an NTP-synchronised one. (With the launcher's single /clock on host 0, a cut host's sim time would
simply stop — its agents freeze instead of detecting the lost link, which is not what a real link loss does.)

The test process in the root namespace cannot see DDS inside the namespaces, so everything is verified from the
recording made on host 0 and from the processes' logs (written to the run folder; the file system is shared).
Expected: after the cut the planner drops agent 2 within about a second of wall time and gives its corridors to
agents 0 and 1; agent 2, hearing nothing from the ground, holds (DISABLED: traffic lost after 3 s, then link lost
after 5 s); after the restore it resumes PATROL (cause "recovered"), its states reach host 0 again and the planner
assigns it corridors again.

Also a command (scripts/multihost_demo.sh wraps it): `python tests/system/test_multihost.py --out DIR` runs the same
and prints the figures. Skips (test) / exits 3 (command) with the reason where namespaces cannot be created.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from uas_bringup.launch_plan import EXECUTABLES, params_document, plan_processes
from uas_bringup.launcher import ProcessSet, prepare_run_dir
from uas_bringup.scenario import parse_scenario
from uas_sim.netns import HostNetwork, available, run_namespaces

pytestmark = pytest.mark.system
BIN = Path(sys.executable).parent
HOST_OF = {"recorder": 0, "traffic": 0, "planner": 0, "reach": 0}
AGENT_HOST = {0: 1, 1: 1, 2: 2}
CUT_AT, CUT_FOR, AFTER = 14.0, 10.0, 10.0   # [s] from the start: cut host 2, restore after CUT_FOR, run AFTER more

PROBE = """
import sys, rclpy
expected = set(sys.argv[1].split(","))
rclpy.init()
node = rclpy.create_node("multihost_probe")
try:
    while rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.1)
        if expected <= {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}:
            print("up", flush=True)
            break
except KeyboardInterrupt:
    pass
"""


def scenario_data() -> dict:
    return {
        "schema_version": 1, "name": "multihost", "origin": {"lat": 52.46, "lon": 5.52, "alt": 0.0},
        "duration": 120.0, "seed": 5,
        "area": {"polygon": [[-75, -20], [75, -20], [75, 20], [-75, 20]], "sensor_range": 25.0,
                 "orientation_deg": 90.0, "decay_time": 60.0, "patrol_altitude": 8.0},
        "agents": {"count": 3, "start_line": [[-62, -24], [62, -24]]},
        "traffic": {"runways": [{"name": "09", "threshold": [2500, 600, 0], "course_deg": 90.0, "length": 2000.0}],
                    "flights": [{"kind": "departure", "runway": "09", "start_time": 0.0, "category": "small",
                                 "icao": 0x4CA2D1, "callsign": "EXS41K"}]},
        "safety": {"uncertified": True},  # the Hummingbird has no valid tracking-error certificate
    }


class MultiHostRun:
    """The processes of one scenario placed on the hosts of a HostNetwork."""

    def __init__(self, net: HostNetwork, out: Path, domain: int) -> None:
        src = out / "multihost.yaml"
        out.mkdir(parents=True, exist_ok=True)
        src.write_text(yaml.safe_dump(scenario_data()))
        self.scenario = parse_scenario(scenario_data(), source=str(src))
        self.specs = [s for s in plan_processes(self.scenario) if s.kind != "clock"]
        self.run_dir, self.params = prepare_run_dir(self.scenario, out / "run", self.specs)
        doc = params_document(self.scenario, self.specs, recording=str(self.run_dir / "recording.mcap"),
                              use_sim_time=False)
        self.params.write_text(yaml.safe_dump(doc, sort_keys=False))
        self.net = net
        self.sets = [ProcessSet(net.environment(i, domain), self.run_dir / "logs", self.params)
                     for i in range(len(net.hosts))]
        self.probe = self.run_dir / "logs" / "probe.log"
        self.events: dict[str, float] = {}   # what the driver did, at which wall time [s since the epoch]

    def host_of(self, spec) -> int:
        return AGENT_HOST[spec.ident] if spec.kind == "agent" else HOST_OF[spec.kind]

    def start(self, timeout: float = 120.0) -> None:
        for spec in self.specs:
            self.sets[self.host_of(spec)].start(spec, self.net.exec_argv(self.host_of(spec),
                                                                         [str(BIN / EXECUTABLES[spec.kind])]))
        expected = ",".join(s.fqn for s in self.specs)
        with self.probe.open("wb") as log:
            self.probe_proc = subprocess.Popen(
                self.net.exec_argv(0, [sys.executable, "-c", PROBE, expected]), env=self.sets[0].env,
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self._wait(lambda: "up" in self._probe_lines(), timeout, "every node up (seen from host 0)")
        self.events["up"] = time.time()

    def _probe_lines(self) -> list[str]:
        try:
            return self.probe.read_text(errors="replace").split()
        except OSError:
            return []

    def _wait(self, cond, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            dead = [p.spec.label for s in self.sets for p in s.dead_unexpectedly()]
            if dead:
                raise RuntimeError(f"died: {dead}\n{self.logs()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out waiting for {what}\n{self.logs()}")
            time.sleep(0.05)

    def run_until(self, t: float) -> None:
        """Until wall time `t` [s since the epoch], failing at once if a process dies."""
        self._wait(lambda: time.time() >= t, t - time.time() + 5.0, "the run")

    def cut(self, host: int) -> None:
        self.net.cut(host)
        self.events[f"cut {host}"] = time.time()

    def restore(self, host: int) -> None:
        self.net.restore(host)
        self.events[f"restore {host}"] = time.time()

    def stop(self) -> None:
        for s in self.sets:   # agents first, host 0 (with the recorder) last
            if s is not self.sets[0]:
                s.stop_all()
        self.sets[0].stop_all()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.probe_proc.pid, signal.SIGINT)
        with contextlib.suppress(Exception):
            self.probe_proc.wait(timeout=10)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.probe_proc.pid, signal.SIGKILL)

    def logs(self, lines: int = 15) -> str:
        return "\n".join(f"----- {p.spec.label} (exit {p.popen.poll()}) -----\n{p.tail(lines)}"
                         for s in self.sets for p in s.running)

    def log(self, label: str) -> str:
        return (self.run_dir / "logs" / f"{label}.log").read_text(errors="replace")


def run_demo(out: Path, domain: int) -> dict:
    """Run the scenario with host 2's link cut and restored; return the figures (raises on a broken expectation)."""
    with HostNetwork(3, run_id=f"mh{os.getpid() % 100000}") as net:
        run = MultiHostRun(net, out, domain)
        try:
            run.start()
            run.run_until(run.events["up"] + CUT_AT)
            run.cut(2)
            run.run_until(run.events["cut 2"] + CUT_FOR)
            run.restore(2)
            run.run_until(run.events["restore 2"] + AFTER)
        finally:
            run.stop()
        return analyse(run)


def analyse(run: MultiHostRun) -> dict:
    from uas_sim.recorder_node import decoded

    t_cut, t_back = run.events["cut 2"], run.events["restore 2"]
    maps, states2, assign2 = [], [], []
    for rec, msg in decoded(str(run.run_dir / "recording.mcap"), ["/planner/corridors", "/uav2/state",
                                                                   "/uav2/assignment"]):
        t = rec.log_time_ns * 1e-9
        (maps if rec.topic == "/planner/corridors" else states2 if rec.topic == "/uav2/state" else
         assign2).append((t, msg))
    owned = {c.corridor_id for t, m in maps if t < t_cut for c in m.corridors if c.assigned_agent == 2}
    t_dropped = next(t for t, m in maps if t > t_cut and all(c.assigned_agent != 2 for c in m.corridors))
    given = {c.corridor_id: c.assigned_agent for t, m in maps if t_dropped <= t < t_back for c in m.corridors
             if c.corridor_id in owned and c.assigned_agent in (0, 1)}
    last_before = max(t for t, _s in states2 if t < t_back)
    back = [(t, s) for t, s in states2 if t > t_back]
    t_rejoined = next(t for t, m in maps if t > t_back and any(c.assigned_agent == 2 for c in m.corridors))
    log2 = run.log("agent2")
    return {
        "cut_at_s": round(t_cut - run.events["up"], 2), "restored_at_s": round(t_back - run.events["up"], 2),
        "agent2_corridors_before": sorted(owned),
        "planner_dropped_agent2_after_s": round(t_dropped - t_cut, 2),
        "agent2_corridors_given_to": given,
        "agent2_last_state_at_host0_after_cut_s": round(last_before - t_cut, 2),
        "agent2_fail_safe_log": [f"{float(ln.split('] [')[1].split(']')[0]) - t_cut:+.1f} s after the cut: "
                                 + ln.split("]: ", 1)[1] for ln in log2.splitlines()
                                 if "mode " in ln and "DISABLED" in ln],
        "agent2_first_state_after_restore": {"after_s": round(back[0][0] - t_back, 2),
                                             "mode": back[0][1].mode, "cause": back[0][1].mode_cause} if back
        else None,
        "agent2_final": {"mode": back[-1][1].mode, "cause": back[-1][1].mode_cause} if back else None,
        "planner_reassigned_agent2_after_restore_s": round(t_rejoined - t_back, 2),
        "agent2_new_assignment_after_restore": any(t > t_back for t, _a in assign2),
    }


@pytest.fixture
def namespaces_available():
    ok, why = available()
    if not ok:
        pytest.skip(f"network namespaces cannot be created here ({why}); the multi-host test needs root and iproute2")


def test_cut_host_link_agent_holds_others_replan_then_it_rejoins(namespaces_available, tmp_path):
    from uas_msgs.msg import AgentState

    domain = int(os.environ.get("UAS_MULTIHOST_DOMAIN") or 60 + (os.getpid() + 7) % 20)
    fig = run_demo(tmp_path, domain)
    print(json.dumps(fig, indent=1))
    assert fig["agent2_corridors_before"], "agent 2 patrolled before the cut"
    assert fig["planner_dropped_agent2_after_s"] < 2.5          # liveliness lease 1 s + a planner period (1 s)
    assert fig["agent2_corridors_given_to"], "its corridors go to the agents on host 1"
    assert fig["agent2_last_state_at_host0_after_cut_s"] < 1.0   # the link really was cut
    causes = " | ".join(fig["agent2_fail_safe_log"])
    assert "PATROL -> DISABLED: traffic lost" in causes or "PATROL -> DISABLED: link lost" in causes, causes
    assert "DISABLED -> PATROL: recovered" in causes or fig["agent2_final"]["cause"] == "recovered"
    assert fig["agent2_first_state_after_restore"]["after_s"] < 3.0
    assert fig["agent2_final"]["mode"] in (AgentState.MODE_PATROL, AgentState.MODE_EMERGENCY_AVOID)
    assert fig["planner_reassigned_agent2_after_restore_s"] < 5.0
    assert fig["agent2_new_assignment_after_restore"]
    assert run_namespaces(f"mh{os.getpid() % 100000}") == []


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Multi-host demo: host 2's link cut and restored (see docstring)")
    parser.add_argument("--out", type=Path, default=Path("runs") / f"multihost-{time.strftime('%Y%m%d-%H%M%S')}")
    parser.add_argument("--domain-id", type=int, default=60 + os.getpid() % 20)
    args = parser.parse_args(argv)
    ok, why = available()
    if not ok:
        print(f"multihost: network namespaces cannot be created here: {why}", file=sys.stderr)
        return 3
    fig = run_demo(args.out.resolve(), args.domain_id)
    print(json.dumps(fig, indent=1))
    (args.out / "multihost.json").write_text(json.dumps(fig, indent=1))
    print(f"run folder {args.out} (recording.mcap from host 0, logs/)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
