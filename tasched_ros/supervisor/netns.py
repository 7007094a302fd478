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

``tc netem`` puts latency and loss on a host's link (both directions); :meth:`NetnsHosts.set_link`
cuts it for real. Requires root and iproute2.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..core.errors import InputError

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

    def __init__(self, names: Sequence[str], tag: int, folder: Path) -> None:
        require_root()
        if not 0 <= tag <= 232 or len(names) > 250:
            raise InputError("at most 250 hosts and a tag in [0, 232]", source="--hosts",
                             value=tag)
        self.tag, self.folder = tag, folder
        self.switch = f"ts{tag}-sw"
        self.hosts = {n: Host(n, f"ts{tag}-{k}", f"10.254.{tag}.{k + 1}", f"ts{tag}p{k}")
                      for k, n in enumerate(names)}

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
            ip("-n", self.switch, "link", "add", h.port, "type", "veth", "peer", "name", "eth0",
               "netns", h.netns)
            ip("-n", self.switch, "link", "set", h.port, "master", "br0", "up")
            ip("-n", h.netns, "addr", "add", f"{h.address}/24", "dev", "eth0")
            ip("-n", h.netns, "link", "set", "eth0", "up")
            ip("-n", h.netns, "route", "add", "224.0.0.0/4", "dev", "eth0")  # DDS discovery
            (self.folder / f"{h.name}.xml").write_text(self.profile(h.name))

    def remove(self) -> None:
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
        libc = ctypes.CDLL(None, use_errno=True)
        fd = os.open(NETNS_DIR / self.hosts[name].netns, os.O_RDONLY)
        try:
            if libc.setns(fd, CLONE_NEWNET) != 0:
                raise OSError(ctypes.get_errno(), f"setns into {self.hosts[name].netns}")
        finally:
            os.close(fd)

    def netem(self, name: str, netem: Netem) -> None:
        """Latency and loss on both ends of the host's link."""
        h = self.hosts[name]
        rule = ["netem", "delay", f"{netem.delay_ms:g}ms", "loss", f"{netem.loss_pct:g}%"]
        ip_ns = (("-n", h.netns), "eth0"), (("-n", self.switch), h.port)
        for (flag, ns), dev in ip_ns:
            proc = subprocess.run(["tc", flag, ns, "qdisc", "replace", "dev", dev, "root", *rule],
                                  capture_output=True, text=True, check=False)
            if "qdisc kind is unknown" in proc.stderr:
                raise InputError("this kernel has no netem qdisc (sch_netem); latency and loss "
                                 "cannot be emulated here", source="--netem", value=name)
            if proc.returncode:
                raise RuntimeError(f"tc netem on {dev}: {proc.stderr.strip()}")

    def set_link(self, name: str, up: bool) -> None:
        """Cut (or restore) the host's link at the switch: its processes hear nobody."""
        ip("-n", self.switch, "link", "set", self.hosts[name].port, "up" if up else "down")
