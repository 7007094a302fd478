"""Sites on private hosts (network namespaces joined by a bridge), and a link cut for real.

One night on private hosts serves two tests: ALMA's link stays up all night, Cerro Tololo's is
cut mid-night; the whole ledger must equal the offline run.

These tests create and remove their own namespaces (``ts<domain>-*``), so they need root; as
CI and the developers' machines run as root they run everywhere here, and elsewhere they say
why they cannot.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from proc_tree import descendants

from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.core.sim.verify import compare, simulate_offline
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.supervisor.netns import NETNS_DIR, Netem, NetnsHosts
from tasched_ros.supervisor.night import Night, parse_args

pytestmark = [pytest.mark.ros,
              pytest.mark.skipif(os.geteuid() != 0, reason="network namespaces need root")]


def namespaces(tag: int) -> list[str]:
    return sorted(p.name for p in NETNS_DIR.glob(f"ts{tag}-*")) if NETNS_DIR.exists() else []


def net_namespace(pid: int) -> str:
    return os.readlink(f"/proc/{pid}/ns/net")


@pytest.fixture(scope="module")
def cut_night(pair_config, tmp_path_factory, night, ros_domain_id):
    """One night on private hosts, Cerro Tololo's link cut for real for 5000 sim s mid-night
    (5 s wall at 1000x); which network namespace each node ran in, and whether it mapped
    Fast DDS's shared memory, seen from /proc while they ran. ALMA's link stays up but is slow
    and lossy (150 ms and 1 % each way, through the user-space wire): reliable DDS must still
    carry every result."""
    out = tmp_path_factory.mktemp("hosts") / "run"
    cmd = night(pair_config, out, "--hosts", "netns", "--domain-id", str(ros_domain_id),
                "--no-report", "--cut", "cerro_tololo=3000,5000", "--netem", "alma=150,1")
    cmd[cmd.index("--speed") + 1] = "1000"
    log = out.parent / "tasched-night.log"
    seen: dict[int, tuple[str, bool]] = {}
    with open(log, "w") as stdout:
        proc = subprocess.Popen(cmd, stdout=stdout, stderr=subprocess.STDOUT, text=True)
        try:
            deadline = time.monotonic() + 300.0
            while proc.poll() is None and time.monotonic() < deadline:  # the nodes, running
                for pid in descendants(proc.pid):
                    try:
                        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
                        maps = Path(f"/proc/{pid}/maps").read_text()
                        if b"--params-file" in cmdline and b"ip\0netns" not in cmdline:
                            seen[pid] = (net_namespace(pid), "/dev/shm/fastrtps" in maps)
                    except OSError:
                        pass
                time.sleep(0.5)
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
    return out, proc.returncode, log.read_text(), seen


def test_a_night_on_private_hosts_keeps_every_node_on_its_host(cut_night, ros_domain_id):
    out, status, stdout, seen = cut_night
    assert status == 0, stdout[-3000:]
    info = json.loads((out / "night.json").read_text())
    assert sorted(info["hosts"]) == ["alma", "cerro_tololo", "global"]
    assert info["hosts"]["alma"]["netem"] == {"delay_ms": 150.0, "loss_pct": 1.0}
    assert info["hosts"]["cerro_tololo"]["netem"] is None
    root = net_namespace(os.getpid())
    spaces = {ns for ns, _ in seen.values()}
    assert len(seen) >= 6 and root not in spaces and len(spaces) == 3, seen
    assert not any(shm for _, shm in seen.values()), "a node used shared memory across hosts"
    assert namespaces(ros_domain_id) == [], "the run left namespaces behind"


TALKER = textwrap.dedent("""
    import sys, time, rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node(sys.argv[1])
    pub = node.create_publisher(String, "/hosts_probe", 10)
    node.create_subscription(String, "/hosts_probe",
                             lambda m: print(m.data, f"{time.monotonic():.3f}", flush=True), 10)
    k = 0
    while True:  # until the test stops it
        pub.publish(String(data=f"{sys.argv[1]} {k} {time.monotonic():.3f}"))
        k += 1
        rclpy.spin_once(node, timeout_sec=0.05)
""")


def heard_from_b(path: Path) -> list[float]:
    """When (the machine's monotonic clock) host a heard each of b's messages so far.

    The time a heard it, not the time b sent it: after the link is back, the reliable writer
    sends again what it still holds from just before (its last 10), sent during the cut but
    never carried by it (seen in a CI run).
    """
    return [float(line.split()[3]) for line in path.read_text().splitlines()
            if line.startswith("b ") and len(line.split()) == 4]


def wait_until(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def test_a_cut_link_carries_nothing_until_it_is_restored(tmp_path, ros_domain_id):
    """Two hosts talk; the site's link goes down, then up: only the gap is silent."""
    hosts = NetnsHosts(["a", "b"], ros_domain_id, tmp_path / "hosts")
    heard = tmp_path / "a_heard.txt"  # what host a heard
    with hosts:
        procs = []
        try:
            for name in ("a", "b"):
                env = hosts.environment(name, {**os.environ,
                                               "ROS_DOMAIN_ID": str(ros_domain_id)})
                with open(heard if name == "a" else tmp_path / "b_heard.txt", "w") as out:
                    procs.append(subprocess.Popen(
                        hosts.command(name, [sys.executable, "-c", TALKER, name]), env=env,
                        stdout=out, stderr=subprocess.STDOUT, text=True))
            wait_until(lambda: heard_from_b(heard), 60.0, "host a to hear host b")
            cut = time.monotonic()
            hosts.set_link("b", up=False)
            time.sleep(4.0)
            back = time.monotonic()
            hosts.set_link("b", up=True)
            wait_until(lambda: any(t > back for t in heard_from_b(heard)), 60.0,
                       "host a to hear host b again")
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                p.wait(timeout=30)
    times = heard_from_b(heard)
    assert any(t < cut for t in times), heard.read_text()[-2000:]
    assert not any(cut + 1.0 < t < back for t in times), "messages crossed a cut link"
    assert namespaces(ros_domain_id) == []


ECHO = textwrap.dedent("""
    import socket, sys
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((sys.argv[1], 47000))
    print("ready", flush=True)
    while True:
        data, peer = sock.recvfrom(2048)
        sock.sendto(data, peer)
""")

PROBE = textwrap.dedent("""
    import json, socket, sys, time
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent, rtts = {}, []

    def drain(timeout):
        sock.settimeout(timeout)
        try:
            while True:
                data, _ = sock.recvfrom(2048)
                rtts.append(time.monotonic() - sent[int(data)])
        except socket.timeout:
            pass

    for k in range(int(sys.argv[2])):
        sent[k] = time.monotonic()
        sock.sendto(str(k).encode(), (sys.argv[1], 47000))
        drain(0.02)  # a probe each 20 ms, echoes timed as they come
    drain(2.0)  # the last ones, past any delay
    print(json.dumps(rtts))
""")


def test_a_slow_lossy_link_delays_and_drops_what_crosses_it(tmp_path, ros_domain_id):
    """Host b's link: 150 ms and 10 % loss each way (--netem b=150,10). UDP echoes from b to
    host a (whose link is clean), timed by plain sockets: none comes back in under 300 ms,
    most within 360 ms, and about 0.9 x 0.9 of them come back at all; a cut still cuts."""
    hosts = NetnsHosts(["a", "b"], ros_domain_id, tmp_path / "hosts",
                       {"b": Netem(150.0, 10.0)})
    a = hosts.hosts["a"].address
    with hosts:
        server = subprocess.Popen(hosts.command("a", [sys.executable, "-c", ECHO, a]),
                                  stdout=subprocess.PIPE, text=True)
        try:
            assert server.stdout.readline().strip() == "ready"
            subprocess.run(hosts.command("b", [sys.executable, "-c", PROBE, a, "20"]),
                           check=True, capture_output=True)  # ARP through the wire
            probe = subprocess.run(hosts.command("b", [sys.executable, "-c", PROBE, a, "400"]),
                                   check=True, capture_output=True, text=True)
            rtts = sorted(json.loads(probe.stdout))
            hosts.set_link("b", up=False)
            cut = subprocess.run(hosts.command("b", [sys.executable, "-c", PROBE, a, "50"]),
                                 check=True, capture_output=True, text=True)
        finally:
            server.kill()
            server.wait()
    assert rtts[0] >= 0.300, rtts[:5]
    assert rtts[len(rtts) // 2] < 0.360, rtts
    assert 0.70 * 400 < len(rtts) < 0.92 * 400, len(rtts)
    assert json.loads(cut.stdout) == []
    assert namespaces(ros_domain_id) == []


def test_a_site_cut_off_mid_night_loses_no_result(cut_night, pair_config, ros_domain_id):
    """Cut off, Cerro Tololo observes on, hears the global scheduler again, sends its stored
    results again, and the ledger holds each result exactly once -- the night equals the
    offline run. (Cut off from the global host the site also loses /clock, so in simulation it
    produces little during the cut; that a result DDS never delivered is re-sent is shown by
    test_site_scheduler.py and test_global_restart.py.)"""
    out, status, stdout, _ = cut_night
    assert status == 0, stdout[-3000:]
    cut = json.loads((out / "night.json").read_text())["cuts"][0]
    assert cut["down_wall_s"] is not None and cut["up_wall_s"] > cut["down_wall_s"] + 4.0
    site_log = (out / "logs" / "site_cerro_tololo.log").read_text()
    assert "re-sent" in site_log and "heard again" in site_log, site_log[-3000:]
    offline = simulate_offline(load_run_config(pair_config))
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        graph = ledger.observations()
    assert offline.planned_task_ids <= set(graph.task_id.tolist())
    result = compare(graph, offline.table)
    assert result.identical, result
    assert namespaces(ros_domain_id) == []


@pytest.mark.parametrize(("args", "named"), [
    (["--cut", "cerro_tololo=3600,600"], "--hosts netns"),  # no link without private hosts
    (["--hosts", "netns", "--cut", "nowhere=3600,600"], "nowhere"),
    (["--hosts", "netns", "--cut", "alma=3600"], "3600"),
    (["--hosts", "netns", "--cut", "alma=3600,-5"], "-5"),
])
def test_a_bad_cut_is_refused_naming_it(pair_config, tmp_path, args, named):
    with pytest.raises(InputError, match=named.replace("-", r"\-")):
        Night(parse_args(["--config", str(pair_config), "--out", str(tmp_path / "run"), *args]))
