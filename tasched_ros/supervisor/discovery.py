"""A Fast DDS discovery server for a night: each process learns only the endpoints it matches.

With SIMPLE discovery every participant of a night learns every endpoint of every other one --
a site process has 39 services (a request and a reply endpoint each) and 28 topic endpoints,
most of them ROS boilerplate (parameter and lifecycle services, /rosout, /parameter_events)
that nobody else uses -- and at 25 processes on two cores that is most of the start-up
(docs/performance.md, "A discovery server"). With a discovery server (``tasched-night
--discovery server``) each participant is a *client*: it sends its discovery data to the server
only, and the server passes it the data of the endpoints whose topics it shares.

The server is the wheel's ``fast-discovery-server`` (Fast DDS 2.14), one more supervised process,
listening on UDP ``127.0.0.1:<port>`` only, the port :func:`server_port` of the night's domain
(below 7400, where no DDS domain has its ports, so it collides with none; one per domain, so
nights on different domains keep apart). rmw_fastrtps makes a participant a client when
``ROS_DISCOVERY_SERVER`` is set (Fast DDS reads it for a participant whose discovery protocol is
SIMPLE, which ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` leaves), a *super client*, which
learns everything, with ``ROS_SUPER_CLIENT=TRUE``: a process that reads the whole graph -- the
bag recorder records every topic it discovers; an operator's ``ros2 topic list`` -- must be one.
If the server ends, the supervisor starts it again: clients that matched each other go on
talking (discovery is done, data flows between them directly). But a killed server sends no
farewell, and clients that hear a new one (same GUID) before their lease on the old one ran out
never tell it their endpoints again: a process started after that (a restarted global
scheduler) then found nobody, asked for a restart, and the sites with it (measured with an
immediate restart, ``test_discovery_server.py``). The server's backup (``-b``), meant for
this, aborts when it restores in this Fast DDS build (glibc ``malloc assertion failure``,
every time). So the server announces a short lease (:data:`LEASE_S`, its XML profile) and is
started again only once that has run out (:data:`RESTART_DELAY_S`): the clients have dropped
the old one and tell the new one everything, as at start-up.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

#: ``tasched-night --discovery``: SIMPLE (every participant finds every other) or a server.
MODES = ("simple", "server")
#: The server's port is this plus the domain id: 7000-7232, below DDS's ports (7400 and up).
PORT_BASE = 7000
#: The supervisor's name for the server process (its log file, its restarts).
PROCESS = "discovery_server"
#: The lease the server announces (s) and how often it renews it: short, so that its clients
#: see a killed server gone soon; long enough that a server starved of CPU for a few seconds
#: on a loaded machine is not dropped (that would cost a re-announcement, nothing else).
LEASE_S = 4
ANNOUNCE_S = 1
#: A server that ended starts again after this many wall seconds: its clients' lease on it ran out.
RESTART_DELAY_S = LEASE_S + 1.0
#: The server's discovery settings: the ``<builtin>`` of its participant profile.
BUILTIN = f"""
      <builtin>
        <discovery_config>
          <discoveryProtocol>SERVER</discoveryProtocol>
          <leaseDuration><sec>{LEASE_S}</sec></leaseDuration>
          <leaseAnnouncement><sec>{ANNOUNCE_S}</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>"""
#: The server's profile on one machine (on the private hosts: the global host's, with BUILTIN).
PROFILE = f"""<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="tasched_discovery_server" is_default_profile="true">
    <rtps>{BUILTIN}
    </rtps>
  </participant>
</profiles>
"""
SERVER_VAR = "ROS_DISCOVERY_SERVER"
SUPER_CLIENT_VAR = "ROS_SUPER_CLIENT"


def server_port(domain_id: int) -> int:
    """The UDP port of a night's discovery server on ``domain_id``."""
    return PORT_BASE + domain_id


def udp_port_holders(port: int, proc: Path = Path("/proc")) -> list[str]:
    """``pid (command)`` of each process with a UDP socket bound to ``port`` (IPv4).

    A restarted server that cannot bind its port exits at once ("Discovery Server wasn't able
    to allocate the specified listening port"); seen twice in CI, never reproduced alone. The
    supervisor names who held the port then (the second time: a global scheduler restarted
    while the server was down, which the supervisor now waits with): the kernel's socket
    table (``/proc/net/udp``) and each process's open descriptors (those this user may read).
    """
    try:
        rows = (proc / "net" / "udp").read_text().splitlines()[1:]
    except OSError:
        return []
    inodes = {f"socket:[{r.split()[9]}]" for r in rows
              if int(r.split()[1].rsplit(":", 1)[1], 16) == port}
    holders = []
    for pid_dir in (d for d in proc.iterdir() if d.name.isdigit()) if inodes else ():
        try:
            held = any(os.readlink(fd) in inodes for fd in (pid_dir / "fd").iterdir())
            command = (pid_dir / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
        except OSError:
            continue  # gone meanwhile, or not ours to read
        if held:
            holders.append(f"{pid_dir.name} ({command[:120]})")
    return holders


@cache
def library_path() -> str:
    """Where the wheel's Fast DDS libraries are: the binary's own RPATH misses them."""
    try:
        fastrtps = distribution("ros_fastrtps")
    except PackageNotFoundError:  # a ROS install from a setup script: its own paths work
        return ""
    dirs = {fastrtps.locate_file("ros_fastrtps.libs")}
    dirs |= {Path(fastrtps.locate_file(f)).parent for f in fastrtps.files or ()
             if f.name.startswith("libfastrtps.so")}
    return ":".join(str(Path(d).resolve()) for d in sorted(dirs, key=str))


@dataclass(frozen=True)
class DiscoveryServer:
    """One night's server: where it listens and how it, and its clients, are started."""

    address: str
    port: int

    @property
    def locator(self) -> str:
        """The value of ``ROS_DISCOVERY_SERVER`` (server id 0: the first of the list)."""
        return f"{self.address}:{self.port}"

    def command(self, executable: str, profile: Path) -> list[str]:
        """Server id 0 with the lease of ``profile`` (:data:`PROFILE` written there)."""
        return [executable, "-i", "0", "-l", self.address, "-p", str(self.port),
                "-x", str(profile)]

    def environment(self, base: Mapping[str, str]) -> dict[str, str]:
        """``base`` with the wheel's libraries on the loader's path (the server only)."""
        env = dict(base)
        env["LD_LIBRARY_PATH"] = ":".join(p for p in (library_path(),
                                                     env.get("LD_LIBRARY_PATH", "")) if p)
        return env

    def client_environment(self, base: Mapping[str, str], whole_graph: bool = False
                           ) -> dict[str, str]:
        """``base`` for a client of this server; a super client if it reads ``whole_graph``."""
        env = dict(base)
        env[SERVER_VAR] = self.locator
        if whole_graph:
            env[SUPER_CLIENT_VAR] = "TRUE"
        else:
            env.pop(SUPER_CLIENT_VAR, None)
        return env


def without_server(base: Mapping[str, str]) -> dict[str, str]:
    """``base`` with no server set: SIMPLE discovery, whatever the operator's shell exported."""
    return {k: v for k, v in base.items() if k not in (SERVER_VAR, SUPER_CLIENT_VAR)}
