"""Sites on their own hosts: one Linux network namespace per host, joined by a private bridge.

``tasched-night --hosts netns`` runs the global level (global scheduler, clock, weather, bag
recorder, and the supervisor's own monitor) on one host and every site on a host of its own, the
way an array is deployed: the processes of different hosts share no loopback and no shared
memory, only the bridge. Nothing is created in the machine's own network namespace -- the bridge
lives in a namespace of its own, so no packet can reach a real interface -- and everything is
removed when the run ends.

DDS across the hosts: ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (multicast discovery on the
bridge's subnet only) and a Fast DDS profile per host whose only transport is UDPv4 on the
host's bridge address: Fast DDS's shared-memory transport would otherwise carry the traffic of
processes in different namespaces past the network (``/dev/shm`` is shared), and a cut link
would cut nothing. The same profile is what a real deployment uses (docs/deployment.md).

A host given a :class:`Netem` (latency, loss) hangs on the switch through two TAP devices
instead of a veth pair, with a :mod:`.wire` process between them that delays and drops frames
in both directions -- ``tc netem`` in user space, for kernels without ``sch_netem``.
:meth:`NetnsHosts.set_link` cuts a link for real. Requires root and iproute2.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from ..core.errors import InputError
from .procgroup import child_setup

CLONE_NEWNET = 0x40000000
NETNS_DIR = Path("/var/run/netns")
PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>bridge_udp</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>{address}</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="tasched_host" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>bridge_udp</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>{builtin}
    </rtps>
  </participant>
</profiles>
"""


@dataclass(frozen=True)
class Host:
    """One private host: its namespace, bridge address and the switch port it hangs on."""

    name: str
    netns: str
    address: str
    port: str


@dataclass(frozen=True)
class Netem:
    """Latency (ms) and loss (%) on a host's link, each direction."""

    delay_ms: float = 0.0
    loss_pct: float = 0.0

    @classmethod
    def parse(cls, text: str, source: str) -> Netem:
        """``150`` or ``150,1`` (delay ms, loss %)."""
        parts = text.split(",")
        try:
            values = [float(p) for p in parts]
        except ValueError as err:
            raise InputError("expected DELAY_MS[,LOSS_PCT]", source=source, value=text) from err
        if len(values) > 2 or not 0 <= values[0] <= 10_000 or (
                len(values) == 2 and not 0 <= values[1] <= 100):
            raise InputError("expected DELAY_MS in [0, 10000] and LOSS_PCT in [0, 100]",
                             source=source, value=text)
        return cls(*values)


@dataclass
class LinkCut:
    """A host's link down from ``start_s`` to ``end_s`` (``--cut``).

    Both in sim seconds after the first horizon start; with the wall times (supervisor's) it
    really went down and up, once it did.
    """

    host: str
    start_s: float
    end_s: float
    down_wall_s: float | None = None
    up_wall_s: float | None = None

    @classmethod
    def parse(cls, host: str, text: str, source: str) -> LinkCut:
        """``AT,FOR``: down AT sim seconds after the first horizon start, for FOR sim seconds."""
        try:
            at, length = (float(p) for p in text.split(","))
        except ValueError as err:
            raise InputError(f"{text!r}: expected AT,FOR (sim seconds after the first horizon "
                             "start, then how long)", source=source, value=text) from err
        if not (0 <= at < 1e7 and 0 < length < 1e7):
            raise InputError(f"{text!r}: expected AT in [0, 1e7) and FOR in (0, 1e7) sim "
                             "seconds", source=source, value=text)
        return cls(host, at, at + length)


def enter_netns(netns: str) -> None:
    """Move the calling thread (and the threads it starts) into the named network namespace."""
    libc = ctypes.CDLL(None, use_errno=True)
    fd = os.open(NETNS_DIR / netns, os.O_RDONLY)
    try:
        if libc.setns(fd, CLONE_NEWNET) != 0:
            raise OSError(ctypes.get_errno(), f"setns into {netns}")
    finally:
        os.close(fd)


def require_root() -> None:
    if os.geteuid() != 0 or shutil.which("ip") is None:
        raise InputError("network-namespace hosts need root and iproute2 (`ip`)",
                         source="--hosts", value="netns")


def ip(*args: str) -> None:
    proc = subprocess.run(["ip", *args], capture_output=True, text=True, check=False)
    if proc.returncode:
        raise RuntimeError(f"ip {' '.join(args)}: {proc.stderr.strip()}")


class NetnsHosts:
    """The hosts of one run (``tag`` 0..232, e.g. the ROS domain id, keeps runs apart)."""

    #: Frames a TAP end holds for its wire process to read. A TAP's default (500) overflowed in
    #: the discovery burst of a 20-site start (20-40 % of a netem port's frames dropped with a
    #: zero-delay wire, and sites went deaf); a veth delivers at once and never queues.
    TAP_QUEUE = 20_000

    def __init__(self, names: Sequence[str], tag: int, folder: Path,
                 netem: Mapping[str, Netem] | None = None) -> None:
        require_root()
        if not 0 <= tag <= 232 or len(names) > 250:
            raise InputError("at most 250 hosts and a tag in [0, 232]", source="--hosts",
                             value=tag)
        self.tag, self.folder = tag, folder
        self.switch = f"ts{tag}-sw"
        self.hosts = {n: Host(n, f"ts{tag}-{k}", f"10.254.{tag}.{k + 1}", f"ts{tag}p{k}")
                      for k, n in enumerate(names)}
        self.netem = dict(netem or {})
        unknown = sorted(set(self.netem) - set(self.hosts))
        if unknown:
            raise InputError(f"no host {unknown[0]!r}; hosts: {', '.join(self.hosts)}",
                             source="--netem", value=unknown[0])
        self.wires: list[subprocess.Popen] = []

    def __enter__(self) -> NetnsHosts:
        self.remove()  # namespaces of an earlier run with this tag that was killed
        try:
            self.create()
        except BaseException:
            self.remove()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.remove()

    def create(self) -> None:
        ip("netns", "add", self.switch)
        ip("-n", self.switch, "link", "set", "lo", "up")
        ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        ip("-n", self.switch, "link", "set", "br0", "up")
        self.folder.mkdir(parents=True, exist_ok=True)
        for h in self.hosts.values():
            ip("netns", "add", h.netns)
            ip("-n", h.netns, "link", "set", "lo", "up")
            if h.name in self.netem:  # two TAP ends, the wire process between them
                ip("-n", self.switch, "tuntap", "add", "dev", h.port, "mode", "tap")
                ip("-n", h.netns, "tuntap", "add", "dev", "eth0", "mode", "tap")
                for ns, dev in ((self.switch, h.port), (h.netns, "eth0")):
                    ip("-n", ns, "link", "set", "dev", dev, "txqueuelen", str(self.TAP_QUEUE))
            else:
                ip("-n", self.switch, "link", "add", h.port, "type", "veth", "peer", "name",
                   "eth0", "netns", h.netns)
            ip("-n", self.switch, "link", "set", h.port, "master", "br0", "up")
            ip("-n", h.netns, "addr", "add", f"{h.address}/24", "dev", "eth0")
            ip("-n", h.netns, "link", "set", "eth0", "up")
            ip("-n", h.netns, "route", "add", "224.0.0.0/4", "dev", "eth0")  # DDS discovery
            (self.folder / f"{h.name}.xml").write_text(self.profile(h.name))
        for k, (name, rule) in enumerate(sorted(self.netem.items())):
            h = self.hosts[name]
            self.wires.append(subprocess.Popen(
                [sys.executable, "-m", "tasched_ros.supervisor.wire", h.netns, self.switch,
                 h.port, f"{rule.delay_ms:g}", f"{rule.loss_pct:g}", str(self.tag * 1000 + k)],
                preexec_fn=partial(child_setup, 0)))  # dies with the supervisor

    def remove(self) -> None:
        for wire in self.wires:
            wire.terminate()
        for wire in self.wires:
            wire.wait(timeout=10)
        self.wires = []
        for ns in [*(h.netns for h in self.hosts.values()), self.switch]:
            if (NETNS_DIR / ns).exists():
                subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)

    def profile(self, name: str, builtin: str = "") -> str:
        """Host ``name``'s UDP-only Fast DDS profile.

        ``builtin``: discovery settings of its own (a discovery server's, .discovery).
        """
        return PROFILE.format(address=self.hosts[name].address, builtin=builtin)

    def environment(self, name: str, base: Mapping[str, str]) -> dict[str, str]:
        """``base`` with discovery on the bridge subnet and the host's UDP-only profile."""
        env = dict(base)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(self.folder / f"{name}.xml")
        return env

    def command(self, name: str, cmd: Sequence[str]) -> list[str]:
        return ["ip", "netns", "exec", self.hosts[name].netns, *cmd]

    def enter(self, name: str) -> None:
        """Move the calling thread (and the threads it starts) into host ``name``'s network."""
        enter_netns(self.hosts[name].netns)

    def set_link(self, name: str, up: bool) -> None:
        """Cut (or restore) the host's link at the switch: its processes hear nobody."""
        ip("-n", self.switch, "link", "set", self.hosts[name].port, "up" if up else "down")
