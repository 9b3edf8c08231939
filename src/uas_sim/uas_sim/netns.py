"""Test hosts on one machine: Linux network namespaces joined by veth pairs to a bridge in its own namespace.

Why (issue #9, multi-host): the system must be shown across several hosts — planner, reach and traffic on one,
agents on others — with one host's link cut and restored. Nothing may leave the machine, so the "hosts" are network
namespaces made here, and ROS discovery other than LOCALHOST is allowed inside them only.

Topology of one run (run id = the creating process's pid unless given; N hosts):

    namespace uasbr-<run>:  lo, bridge br0, ports p0 .. p(N-1)          (no address, no route: a pure switch)
    namespace uas<i>-<run>: lo, eth0 = 10.77.<subnet>.<i+1>/24, route 224.0.0.0/4 dev eth0 (DDS multicast)
    veth pairs eth0 (host i) <-> p<i> (bridge), created directly inside their namespaces

The root namespace gets no interface, address or route, and no namespace has a default route or NAT, so packets
from the hosts can only reach the other hosts. Names carry the run id, so parallel runs do not collide.

Cutting a host's link (`cut`) sets its bridge port down — the cable is pulled at the switch; the host keeps its
interface, address and routes, as a real host would — and `restore` sets it up again.

ROS inside a host (`ros_overrides`): ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, ROS_STATIC_PEERS = the other hosts'
addresses (discovery does not depend on multicast alone), and FASTDDS_BUILTIN_TRANSPORTS=UDPv4: all namespaces
share /dev/shm, so Fast DDS's default shared-memory transport could carry data between "hosts" past a cut link
(a precaution: in one trial with shared memory left on, delivery also stopped at the cut). The rest of the
environment is `ros_env.ros_environment` (domain id, the Fast DDS profile).

Use (root and iproute2 needed; `available()` says why not):

    with HostNetwork(3) as net:                       # created; always deleted on exit, also on error
        argv = net.exec_argv(0, ["uas-demo", "talker"])
        env = net.environment(0, domain_id=17)        # full environment for a process on host 0
        net.cut(1); net.restore(1)

Command line (scripts/netns_hosts.sh wraps it): `python -m uas_sim.netns run --hosts 3 -- CMD...` creates the hosts,
runs CMD with UAS_NETNS_RUN/UAS_NETNS_HOSTS set, and deletes them whatever happens; `up`, `exec`, `cut`, `restore`,
`down`, `list` do one step each (for interactive use; `down` deletes a run's namespaces).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from uas_sim.ros_env import ros_environment

BRIDGE = "br0"
HOST_IF = "eth0"
MULTICAST = "224.0.0.0/4"
MAX_HOSTS = 250


def _ip() -> str | None:
    return shutil.which("ip") or next((p for p in ("/usr/sbin/ip", "/sbin/ip") if os.access(p, os.X_OK)), None)


def available() -> tuple[bool, str]:
    """(True, "") when namespaces can be made here, else (False, why): not root, no iproute2, netns not permitted."""
    if os.geteuid() != 0:
        return False, "network namespaces need root (euid is not 0)"
    ip = _ip()
    if ip is None:
        return False, "iproute2 'ip' not found"
    probe = f"uasprobe-{os.getpid()}"
    made = subprocess.run([ip, "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return False, f"'ip netns add' failed: {made.stderr.strip()}"
    subprocess.run([ip, "netns", "delete", probe], capture_output=True)
    return True, ""


def list_namespaces() -> list[str]:
    """Names of all named network namespaces (`ip netns list`)."""
    ip = _ip()
    if ip is None:
        return []
    out = subprocess.run([ip, "netns", "list"], capture_output=True, text=True).stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]


def run_namespaces(run_id: str) -> list[str]:
    """The namespaces that belong to one run (host and bridge namespaces)."""
    pattern = re.compile(rf"^uas(\d+|br)-{re.escape(run_id)}$")
    return [n for n in list_namespaces() if pattern.match(n)]


@dataclass(frozen=True)
class Host:
    """One test host: its namespace, index and address."""

    index: int
    namespace: str
    address: str


class HostNetwork:
    """N test hosts on one bridge (module docstring). Context manager: created on enter, deleted on exit."""

    def __init__(self, n_hosts: int, run_id: str | None = None, subnet: int = 1) -> None:
        if isinstance(n_hosts, bool) or not isinstance(n_hosts, int) or not 1 <= n_hosts <= MAX_HOSTS:
            raise ValueError(f"netns.n_hosts: must be an integer in [1, {MAX_HOSTS}], got {n_hosts!r}")
        if isinstance(subnet, bool) or not isinstance(subnet, int) or not 0 <= subnet <= 255:
            raise ValueError(f"netns.subnet: must be an integer in [0, 255], got {subnet!r}")
        self.run_id = str(os.getpid() if run_id is None else run_id)
        if not re.fullmatch(r"[A-Za-z0-9]{1,10}", self.run_id):
            raise ValueError(f"netns.run_id: must be 1-10 letters/digits, got {self.run_id!r}")
        ip = _ip()
        if ip is None:
            raise RuntimeError("iproute2 'ip' not found")
        self._ip = ip
        self.subnet = subnet
        self.bridge_namespace = f"uasbr-{self.run_id}"
        self.hosts = [Host(i, f"uas{i}-{self.run_id}", f"10.77.{subnet}.{i + 1}") for i in range(n_hosts)]

    # ---- lifecycle -------------------------------------------------------------------------------------------
    def _run(self, *args: str) -> None:
        done = subprocess.run([self._ip, *args], capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip() or done.returncode}")

    def create(self) -> HostNetwork:
        """Make the namespaces, bridge and links; on any failure delete what was made and re-raise."""
        try:
            br = self.bridge_namespace
            self._run("netns", "add", br)
            self._run("-n", br, "link", "set", "lo", "up")
            self._run("-n", br, "link", "add", BRIDGE, "type", "bridge")
            self._run("-n", br, "link", "set", BRIDGE, "up")
            for h in self.hosts:
                self._run("netns", "add", h.namespace)
                self._run("-n", h.namespace, "link", "set", "lo", "up")
                self._run("link", "add", HOST_IF, "netns", h.namespace, "type", "veth",
                          "peer", "name", self.port(h.index), "netns", br)
                self._run("-n", br, "link", "set", self.port(h.index), "master", BRIDGE)
                self._run("-n", br, "link", "set", self.port(h.index), "up")
                self._run("-n", h.namespace, "addr", "add", f"{h.address}/24", "dev", HOST_IF)
                self._run("-n", h.namespace, "link", "set", HOST_IF, "up")
                self._run("-n", h.namespace, "route", "add", MULTICAST, "dev", HOST_IF)
        except BaseException:
            self.destroy()
            raise
        return self

    def destroy(self) -> list[str]:
        """Delete every namespace of this run (veths go with them); idempotent. Returns the names deleted."""
        gone = []
        for name in run_namespaces(self.run_id):
            subprocess.run([self._ip, "netns", "delete", name], capture_output=True)
            gone.append(name)
        return gone

    def __enter__(self) -> HostNetwork:
        return self.create()

    def __exit__(self, *exc: object) -> None:
        self.destroy()

    # ---- use -------------------------------------------------------------------------------------------------
    @staticmethod
    def port(index: int) -> str:
        """The bridge-side end of host `index`'s veth pair."""
        return f"p{index}"

    def host(self, index: int) -> Host:
        if not 0 <= index < len(self.hosts):
            raise ValueError(f"netns.host: no host {index} (hosts 0..{len(self.hosts) - 1})")
        return self.hosts[index]

    def cut(self, index: int) -> None:
        """Pull host `index`'s cable at the switch (its bridge port down)."""
        self._run("-n", self.bridge_namespace, "link", "set", self.port(self.host(index).index), "down")

    def restore(self, index: int) -> None:
        """Plug it back in."""
        self._run("-n", self.bridge_namespace, "link", "set", self.port(self.host(index).index), "up")

    def exec_argv(self, index: int, argv: Sequence[str]) -> list[str]:
        """argv that runs `argv` inside host `index` (the environment of the caller is passed through)."""
        return [self._ip, "netns", "exec", self.host(index).namespace, *argv]

    def ros_overrides(self, index: int) -> dict[str, str]:
        """The variables that differ from a LOCALHOST run for a ROS process on host `index` (module docstring)."""
        peers = ";".join(h.address for h in self.hosts if h.index != index)
        env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
        if peers:
            env["ROS_STATIC_PEERS"] = peers
        return env

    def environment(self, index: int, domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
        """Full environment for a ROS process on host `index`: ros_environment + ros_overrides."""
        env = ros_environment(domain_id, "SUBNET", base=base)
        env.update(self.ros_overrides(index))
        return env


# ---- command line ---------------------------------------------------------------------------------------------
def _network(args: argparse.Namespace) -> HostNetwork:
    """The run named on the command line; for an existing run the host count is read from its namespaces."""
    hosts = args.hosts
    if args.command not in ("run", "up"):
        existing = [n for n in run_namespaces(args.run) if not n.startswith("uasbr-")]
        hosts = len(existing) or hosts
    return HostNetwork(hosts, run_id=args.run, subnet=args.subnet)


def _describe(net: HostNetwork) -> str:
    lines = [f"run {net.run_id}: bridge namespace {net.bridge_namespace}"]
    lines += [f"host {h.index}: namespace {h.namespace} address {h.address}" for h in net.hosts]
    return "\n".join(lines)


def _terminate(proc: subprocess.Popen) -> None:
    """SIGTERM the command's process group, SIGKILL what is left after 10 s."""
    for sig, wait in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=wait)
            if sig is signal.SIGTERM:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)  # grandchildren that outlived their parent
                return


def _run_with_hosts(net: HostNetwork, cmd: list[str]) -> int:
    """Create the hosts, run cmd (its own process group), then stop it and delete the hosts — also on SIGTERM/HUP."""

    def stop(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, stop)
    with net:
        print(_describe(net), flush=True)
        env = dict(os.environ, UAS_NETNS_RUN=net.run_id, UAS_NETNS_HOSTS=str(len(net.hosts)),
                   UAS_NETNS_SUBNET=str(net.subnet))
        proc = subprocess.Popen(cmd, env=env, start_new_session=True)
        try:
            return proc.wait()
        finally:
            _terminate(proc)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="netns_hosts", description=__doc__.splitlines()[0])
    parser.add_argument("--hosts", type=int, default=2, help="number of hosts (default 2)")
    parser.add_argument("--run", default=None, help="run id in the namespace names (default: this pid)")
    parser.add_argument("--subnet", type=int, default=1, help="x of 10.77.x.0/24 (default 1)")
    parser.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "17")))
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="create hosts, run a command, delete hosts")
    p_run.add_argument("cmd", nargs=argparse.REMAINDER)
    sub.add_parser("up", help="create hosts (print the run id); delete them with 'down'")
    p_exec = sub.add_parser("exec", help="run a command on one host with its ROS environment")
    p_exec.add_argument("host", type=int)
    p_exec.add_argument("cmd", nargs=argparse.REMAINDER)
    for name in ("cut", "restore"):
        sub.add_parser(name, help=f"{name} one host's link").add_argument("host", type=int)
    sub.add_parser("down", help="delete a run's namespaces")
    sub.add_parser("list", help="list the project's namespaces")
    args = parser.parse_args(argv)
    cmd = list(getattr(args, "cmd", []))
    if cmd[:1] == ["--"]:
        cmd = cmd[1:]
    if args.command == "list":
        print("\n".join(n for n in list_namespaces() if re.match(r"^uas(\d+|br)-", n)))
        return 0
    if args.command in ("exec", "cut", "restore", "down") and args.run is None:
        parser.error(f"{args.command}: --run RUN_ID is required (printed by 'up')")
    ok, why = available()
    if not ok:
        print(f"netns_hosts: {why}", file=sys.stderr)
        return 2
    net = _network(args)
    if args.command == "run":
        if not cmd:
            parser.error("run: a command is needed after --")
        return _run_with_hosts(net, cmd)
    if args.command == "up":
        net.create()
        print(_describe(net))
        return 0
    if args.command == "down":
        print("\n".join(f"deleted {n}" for n in net.destroy()))
        return 0
    if args.command in ("cut", "restore"):
        getattr(net, args.command)(args.host)
        return 0
    if not cmd:
        parser.error("exec: a command is needed after the host")
    return subprocess.call(net.exec_argv(args.host, cmd), env=net.environment(args.host, args.domain))


if __name__ == "__main__":
    sys.exit(main())
