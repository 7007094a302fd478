"""``tasched-night --discovery server``: a night of clients that survives its server's death.

The pair night at 1000x with a Fast DDS discovery server on 127.0.0.1: the scenario SIGKILLs
the server early in the night and, while it is down (the supervisor starts it again once its
clients' lease on it ran out, 5 wall s), the global scheduler. The new global scheduler is a
new participant that only the new server can introduce to the others: the night still ends
with every record identical to the offline run, the bag recorder (a super client) still holds
the topics it could only learn through the server, and night.json names the server and both
restarts. The environment rules, and what the supervisor would start with which environment,
are checked without starting anything.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
from pathlib import Path

import pytest
import yaml

from tasched_ros.core.config import load_run_config
from tasched_ros.core.sim.verify import compare, simulate_offline
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.record.bag_reader import read_messages
from tasched_ros.supervisor import discovery
from tasched_ros.supervisor.night import Night, child_environment, parse_args

SERVER_KILL_S = 1800.0
GLOBAL_KILL_S = 3600.0  # 1.8 wall s later at 1000x: the server is still down


def test_the_holder_of_a_udp_port_is_named_and_a_free_port_has_none():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
        holders = discovery.udp_port_holders(port)
        assert [h.split()[0] for h in holders] == [str(os.getpid())], holders
        assert "python" in holders[0]
    assert discovery.udp_port_holders(port) == []


def test_clients_get_the_server_and_only_whole_graph_readers_are_super_clients(monkeypatch):
    monkeypatch.setenv(discovery.SERVER_VAR, "192.0.2.9:11811")  # an operator's shell
    monkeypatch.setenv(discovery.SUPER_CLIENT_VAR, "TRUE")
    simple = child_environment(121)
    assert discovery.SERVER_VAR not in simple and discovery.SUPER_CLIENT_VAR not in simple
    server = discovery.DiscoveryServer("127.0.0.1", discovery.server_port(121))
    assert server.command("fds", Path("p.xml")) == [
        "fds", "-i", "0", "-l", "127.0.0.1", "-p", "7121", "-x", "p.xml"]
    client = server.client_environment(simple)
    assert client[discovery.SERVER_VAR] == "127.0.0.1:7121"
    assert discovery.SUPER_CLIENT_VAR not in client
    recorder = server.client_environment(simple, whole_graph=True)
    assert recorder[discovery.SUPER_CLIENT_VAR] == "TRUE"
    # every domain's server port is below the ports of every DDS domain (7400 + 250 * id ...)
    assert discovery.server_port(232) < 7400


def test_every_process_of_the_night_is_started_as_a_client(pair_config, tmp_path, monkeypatch):
    """The wiring, without starting anything: what the group would start, with which env."""
    night = Night(parse_args(["--config", str(pair_config), "--out", str(tmp_path / "run"),
                              "--domain-id", "121", "--discovery", "server"]))
    started: dict[str, tuple[list[str], dict[str, str]]] = {}
    monkeypatch.setattr(night.group, "start", lambda name, cmd, env=None, **_: started.update(
        {name: (list(cmd), dict(env))}))
    monkeypatch.setattr(night.group, "fork", lambda name, cmd, env=None, **_: started.update(
        {name: (list(cmd), dict(env))}))
    night.start_discovery_server()
    for spec in night.specs:
        night.launch(spec, fork=spec.name != "bag_recorder")  # both ways of starting
    cmd, env = started.pop(discovery.PROCESS)
    assert cmd[1:8] == ["-i", "0", "-l", "127.0.0.1", "-p", "7121", "-x"]
    assert "ros_fastrtps.libs" in env["LD_LIBRARY_PATH"]
    assert Path(cmd[-1]).read_text() == discovery.PROFILE
    assert set(started) == {s.name for s in night.specs}
    for name, (_cmd, env) in started.items():
        assert env[discovery.SERVER_VAR] == "127.0.0.1:7121", name
        assert env.get(discovery.SUPER_CLIENT_VAR) == ("TRUE" if name == "bag_recorder"
                                                       else None), name


@pytest.mark.ros
def test_a_night_of_clients_survives_its_servers_death(pair_config, tmp_path, night):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"events": [
        {"at_s": SERVER_KILL_S, "kill": discovery.PROCESS},
        {"at_s": GLOBAL_KILL_S, "kill": "global_scheduler"}]}))
    out = tmp_path / "run"
    cmd = night(pair_config, out, "--no-report", "--discovery", "server",
                "--scenario", str(scenario))
    cmd[cmd.index("--speed") + 1] = "1000"
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    record = json.loads((out / "night.json").read_text())
    assert record["discovery_server"] == f"127.0.0.1:{discovery.server_port(record['domain_id'])}"
    restarts = [(r["process"], r["status"]) for r in record["restarts"]]
    # and the global once more if the new one never heard the clock (it asks: status 75)
    assert restarts[:2] == [(discovery.PROCESS, -9), ("global_scheduler", -9)], restarts
    assert restarts[2:] in ([], [("global_scheduler", 75)]), restarts
    fired = json.loads((out / "scenario.json").read_text())
    assert all(e["outcome"].startswith("SIGKILL sent to pid") for e in fired), fired
    offline = simulate_offline(load_run_config(pair_config))
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        result = compare(ledger.observations(), offline.table)
    assert result.identical, result
    # the recorder subscribes to what it discovers: a queue topic only the server told it of
    assert any(True for _ in read_messages(out / "bag", topics={"/alma/t1/queue"}))
