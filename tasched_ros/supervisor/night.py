"""``tasched-night``: one simulated night through the whole node graph, as separate processes.

Starts one ``tasched-site`` process per site (its site scheduler and telescope drivers), the
global scheduler, the sim clock and the weather (forked after importing the core, see
:mod:`.prefork`; ``--exec`` for fresh interpreters), all on one ROS domain with localhost-only
discovery and sim time; shows progress from ``/clock`` and ``/observation_results``; waits for
the global scheduler to exit after the last horizon's results; then stops everything (SIGINT,
then SIGTERM/SIGKILL, whole process groups) and prints the paper's metrics. Ctrl-C stops it all
at once and exits non-zero. The run folder keeps the exact parameters, every process's log, the
ledger, ``plan_statistics.json``, ``summary.json``/``summary.md`` and ``night.json`` (timings).

With ``--managed`` the global scheduler, site schedulers and drivers start unconfigured
(``autostart:=false``) and the supervisor's lifecycle manager (:mod:`.lifecycle`) brings them up
in order -- the global scheduler, each site scheduler, then the drivers -- before the sim clock
may start: the clock waits for the supervisor's own /clock subscription, made once the graph is
active. A node that fails to come up is named on stderr and in night.json (``lifecycle``), the
night does not start, and the exit status is :data:`EXIT_NOT_ACTIVATED`.

With ``--discovery server`` a Fast DDS discovery server on 127.0.0.1 is one more supervised
process and every process its client (:mod:`.discovery`): each learns only the endpoints it
matches, which roughly halves the CPU of the start-up (docs/performance.md).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import yaml

from ..cli.common import (
    config_arguments,
    guarded,
    load_config,
    print_table,
    run_arguments,
    run_folder,
    run_overrides,
    table_legend,
)
from ..cli.progress import live_status
from ..core.config import RunConfig, with_run_folder
from ..core.errors import InputError
from ..core.loop.survey_loop import plan_id_for
from ..core.survey.summary import read_summary, table_rows
from ..ros import names
from . import accounting, discovery, netns, shm
from .prefork import preload
from .procgroup import ProcessGroup
from .restarts import DEAF_AFTER_S, GLOBAL_PROCESS, RestartPolicy
from .scenario import Event, load_scenario

#: ROS domain of a night when neither --domain-id nor ROS_DOMAIN_ID says otherwise.
DEFAULT_DOMAIN_ID = 17
#: Niceness added to every site process. Twenty of them share the machine with the few that
#: all depend on -- the clock, the global scheduler, the recorder -- and on two loaded cores a
#: fair share starved the global scheduler: its heartbeat and the sites' reports went unheard
#: for 30 s and sites judged themselves deaf (docs/performance.md, "A site that hears nothing").
#: On separate hosts it changes nothing.
SITE_NICE = 5
#: The supervisor's own node (it follows /clock: the clock waits for it too).
SUPERVISOR_NODE = "night_supervisor"
CLOCK_RATE_HZ = 10.0  # /clock messages per wall second: every node of the graph wakes on each
EXIT_INTERRUPTED = 130
EXIT_FAILED = 1
EXIT_SITE_LOST = 3  # the night ran, but a site was silent all night (see accounting.py)
EXIT_NOT_ACTIVATED = 4  # --managed: a managed node did not come up (named in night.json)


@dataclass(frozen=True)
class ProcessSpec:
    """One process of the graph: its name (log file), executable, parameters, niceness added.

    ``whole_graph``: it reads the whole graph (the recorder subscribes to every topic it
    discovers), so under a discovery server it is a super client (.discovery).
    """

    name: str
    executable: str
    params: dict[str, object]
    nice: int = 0
    whole_graph: bool = False


@dataclass
class Progress:
    """What the supervisor saw on the graph, with wall times relative to its start."""

    t0: float = field(default_factory=time.monotonic)
    clock_s: float = float("nan")
    first_clock_wall_s: float | None = None
    reached_wall_s: dict[int, float] = field(default_factory=dict)
    plans: list[dict[str, object]] = field(default_factory=list)
    results: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)

    def wall(self) -> float:
        return time.monotonic() - self.t0


def external_drivers(config: RunConfig, items: Sequence[str]) -> dict[str, list[str]]:
    """``SITE/TEL`` items (``--external``) -> telescopes per site; unknown names refused."""
    known = {s.name: [t.name for t in s.telescopes] for s in config.sites()}
    out: dict[str, list[str]] = {}
    for item in items:
        site, _, tel = item.partition("/")
        if tel not in known.get(site, ()):
            listed = ", ".join(f"{s}/{t}" for s, ts in known.items() for t in ts)
            raise InputError(f"no telescope {item!r} in this run (known: {listed})",
                             source="--external", value=item)
        out.setdefault(site, []).append(tel)
    return out


def process_specs(config: RunConfig, config_file: str, overrides: Sequence[str],
                  run_dir: Path, speed: float, clock_rate_hz: float = CLOCK_RATE_HZ,
                  bag_dir: Path | None = None, external: Sequence[str] = (),
                  weather: bool = True, managed: bool = False,
                  watcher: str | None = f"/{SUPERVISOR_NODE}") -> list[ProcessSpec]:
    """Every process of the night and its parameters (identical to what the nodes read).

    With ``bag_dir`` the bag recorder comes first, so it is there when the first topics are.
    ``external`` telescopes (``SITE/TEL``) get no mock driver and, without ``weather``, no
    weather node starts: real nodes serve those topics (docs/interfaces.md, "Plugging in").
    ``managed``: the lifecycle nodes start unconfigured, for the supervisor's manager.
    ``watcher``: the full name of the node that follows the night from outside on /clock (the
    supervisor's; a test's or a bench's own), which the clock waits for too; None: none.
    """
    outside = external_drivers(config, external)
    # days and seed are always spelled out: the params files then say which night this was,
    # and ``overrides`` is never an empty list (which a params file cannot type)
    pinned = [f"simulation.days={config.simulation.days}",
              f"simulation.seed={config.simulation.seed}"]
    models = with_run_folder(config, run_dir).milp.export_dir
    if models != config.milp.export_dir:  # milp.export on: the PuLP models go to <run>/models
        pinned.append(f"milp.export_dir={models}")
    common: dict[str, object] = {"use_sim_time": True, "config_file": config_file,
                                 "overrides": [*overrides, *pinned]}
    sites = config.sites()
    # the clock starts once every node that follows it subscribed /clock, so none misses the
    # start of the night: the global scheduler, the weather, the watcher, the recorder and
    # each site's scheduler (its process builds it after its drivers, whose clocks then follow
    # its subscription: ros/shared_time.py). External nodes are not waited for: they join
    # when they can (the latched queue is there for them)
    clock_nodes = [f"/{names.GLOBAL_SCHEDULER_NODE}", *([watcher] if watcher else []),
                   *([f"/{names.WEATHER_NODE}"] if weather else []),
                   *([f"/{names.BAG_RECORDER_NODE}"] if bag_dir else []),
                   *(f"{names.site_ns(s.name)}/{names.SITE_SCHEDULER_NODE}" for s in sites)]
    specs = [ProcessSpec("bag_recorder", "tasched-bag-recorder",
                         {"use_sim_time": True, "output": str(bag_dir)},
                         whole_graph=True)] if bag_dir else []
    lifecycle = {"autostart": False} if managed else {}
    specs += [
        ProcessSpec(GLOBAL_PROCESS, "tasched-global-scheduler", {
            **common, **lifecycle, "ledger_path": str(run_dir / "ledger.sqlite"),
            "run_dir": str(run_dir),
            "days": int(config.simulation.days), "exit_when_done": True}),
        ProcessSpec("sim_clock", "tasched-sim-clock", {
            **common, "speed": float(speed), "rate_hz": float(clock_rate_hz),
            "hold_for_plans": True,
            "wait_for_nodes": clock_nodes}),
    ]
    if weather:
        specs.append(ProcessSpec("weather", "tasched-weather",
                                 {**common, "sites": [s.name for s in sites]}))
    for s in sites:
        params = {**common, **lifecycle, "site": s.name, "deaf_after_s": DEAF_AFTER_S,
                  "results_path": str(run_dir / "site_results" / f"{s.name}.sqlite"),
                  "journal_dir": str(run_dir / "site_results")}
        if s.name in outside:  # an empty list would be typed BYTE_ARRAY in a params file
            params["external_drivers"] = outside[s.name]
        specs.append(ProcessSpec(f"site_{s.name}", "tasched-site", params, nice=SITE_NICE))
    return specs


def managed_nodes(config: RunConfig, external: Sequence[str] = ()) -> dict[str, list[str]]:
    """The lifecycle nodes of each process of the night (no mock driver: not ours to manage)."""
    outside = external_drivers(config, external)
    nodes = {"global_scheduler": [f"/{names.GLOBAL_SCHEDULER_NODE}"]}
    for s in config.sites():
        nodes[f"site_{s.name}"] = [f"{names.site_ns(s.name)}/{names.SITE_SCHEDULER_NODE}"] + [
            f"{names.telescope_ns(s.name, t.name)}/{names.TELESCOPE_DRIVER_NODE}"
            for t in s.telescopes if t.name not in outside.get(s.name, ())]
    return nodes


def write_params(spec: ProcessSpec, folder: Path) -> Path:
    """A params file for one process: one ``/**`` block, so every node in it reads them."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{spec.name}.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": spec.params}}, sort_keys=False))
    return path


def node_command(spec: ProcessSpec, params_dir: Path, extra: Sequence[str] = ()) -> list[str]:
    """The command line of one process, reading the params file :func:`write_params` wrote."""
    path = params_dir / f"{spec.name}.yaml"
    return [executable(spec.executable), "--ros-args", "--params-file", str(path), *extra]


def child_environment(domain_id: int) -> dict[str, str]:
    """The supervisor's environment with localhost discovery forced and the night's domain.

    No discovery server from the shell: ``--discovery`` says whether the night has one.
    """
    environ = discovery.without_server(os.environ)
    environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    environ.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; conflicts with the range
    environ["ROS_DOMAIN_ID"] = str(domain_id)
    environ["PYTHONUNBUFFERED"] = "1"  # logs show progress as it happens
    return environ


GLOBAL_HOST = "global"


def host_of(spec: ProcessSpec) -> str:
    """The private host a process runs on: its site's, or the global level's."""
    return spec.name.removeprefix("site_") if spec.name.startswith("site_") else GLOBAL_HOST


def executable(name: str) -> str:
    beside = Path(sys.executable).parent / name
    return str(beside) if beside.exists() else name


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="tasched-night", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=table_legend())
    config_arguments(parser)
    run_arguments(parser)
    parser.add_argument("--speed", type=float, default=2000.0,
                        help="sim seconds per wall second (default 2000)")
    parser.add_argument("--clock-rate", type=float, default=CLOCK_RATE_HZ, metavar="HZ",
                        help=f"/clock messages per wall second (default {CLOCK_RATE_HZ:g}; "
                             "every node wakes on each, so lower means less idle load)")
    parser.add_argument("--out", type=Path, default=None, help="run folder (default runs/<stamp>)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help=f"ROS_DOMAIN_ID (default: the environment's, else "
                             f"{DEFAULT_DOMAIN_ID})")
    parser.add_argument("--single-process", action="store_true",
                        help="all nodes in one process and one executor")
    parser.add_argument("--exec", action="store_true",
                        help="start each process as a fresh interpreter (as on separate "
                             "hosts) instead of forking this one, which has the nodes imported")
    parser.add_argument("--timeout", type=float, default=None,
                        help="give up after this many wall seconds (default: from the horizon)")
    parser.add_argument("--no-bag", action="store_true",
                        help="do not record the night's topics into <run folder>/bag")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress line (the final table and messages only)")
    parser.add_argument("--no-report", action="store_true",
                        help="do not write <run folder>/report/ at the end")
    parser.add_argument("--hosts", choices=("local", "netns"), default="local",
                        help="netns: the global level and every site on a private host (a "
                             "network namespace) joined by a bridge; needs root (implies --exec)")
    parser.add_argument("--netem", action="append", default=[], metavar="SITE=MS[,LOSS%%]",
                        help="with --hosts netns: latency (ms) and loss (%%) on a site's link, "
                             "each direction, e.g. --netem subaru=150,1")
    parser.add_argument("--cut", action="append", default=[], metavar="SITE=AT,FOR",
                        help="with --hosts netns: cut a site's link for real (ip link down) AT "
                             "sim seconds after the first horizon start, for FOR sim seconds, "
                             "e.g. --cut subaru=3600,1800")
    parser.add_argument("--scenario", type=Path, default=None, metavar="FILE",
                        help="a YAML list of scripted events (fault, repair, target, kill, cut) "
                             "at sim times; their outcomes go to <run folder>/scenario.json "
                             "(tasched_ros/supervisor/scenario.py)")
    parser.add_argument("--external", nargs="+", default=[], metavar="SITE/TEL",
                        help="telescopes driven by an external (real) driver node: no mock "
                             "driver is started for them")
    parser.add_argument("--no-weather", action="store_true",
                        help="start no weather node: an external station publishes "
                             "/<site>/conditions")
    parser.add_argument("--managed", action="store_true",
                        help="start the global scheduler, site schedulers and drivers "
                             "unconfigured; a lifecycle manager brings them up in order before "
                             "the clock starts (exit status 4 if one fails)")
    parser.add_argument("--transition-timeout", type=float, default=60.0, metavar="S",
                        help="with --managed: wall seconds each lifecycle transition (and each "
                             "node's services, to appear) may take (default 60)")
    parser.add_argument("--discovery", choices=discovery.MODES, default="simple",
                        help="simple: every process discovers every other (default); server: "
                             "a Fast DDS discovery server on 127.0.0.1 (restarted if it ends), "
                             "each process learns only the endpoints it matches (cheaper "
                             "start-up: docs/performance.md)")
    parser.add_argument("--grace", type=float, default=5.0,
                        help="seconds a process gets after SIGINT before SIGTERM, then SIGKILL")
    return parser.parse_args(argv)


def overrides_of(args: argparse.Namespace) -> list[str]:
    return [*args.overrides, *run_overrides(args)]


class Monitor:
    """The supervisor's own node: sim time, plans and results, for the progress line."""

    def __init__(self, domain_id: int, progress: Progress, horizon_starts: Sequence[float],
                 clock: bool = True) -> None:
        from tasched_interfaces.msg import ObservationResult, PlanStatistics

        from ..ros import qos
        from ..ros.harness import RosHarness
        from ..ros.timeconv import from_time_msg

        self.progress = progress
        self._seconds = from_time_msg
        self.horizon_starts = list(horizon_starts)  # before any subscription: callbacks read it
        self.ros = RosHarness(SUPERVISOR_NODE, domain_id=domain_id)
        node = self.ros.node
        if clock:
            self.listen_to_clock()
        node.create_subscription(ObservationResult, names.OBSERVATION_RESULTS_TOPIC,
                                 self._on_result, qos.OBSERVATION_RESULTS_QOS)
        node.create_subscription(PlanStatistics, names.PLAN_STATISTICS_TOPIC, self._on_plan,
                                 qos.PLAN_STATISTICS_QOS)

    def listen_to_clock(self) -> None:
        """Subscribe /clock: the sim clock counts this subscriber before it starts."""
        from rosgraph_msgs.msg import Clock

        from ..ros import qos

        self.ros.node.create_subscription(Clock, names.CLOCK_TOPIC, self._on_clock,
                                          qos.CLOCK_QOS)

    def _on_clock(self, msg) -> None:
        p, now = self.progress, self._seconds(msg.clock)
        with p.lock:
            p.clock_s = now
            if p.first_clock_wall_s is None:
                p.first_clock_wall_s = p.wall()
            for k, start in enumerate(self.horizon_starts):
                if now >= start and k not in p.reached_wall_s:
                    p.reached_wall_s[k] = p.wall()

    def _on_result(self, msg) -> None:
        with self.progress.lock:
            self.progress.results += 1

    def _on_plan(self, msg) -> None:
        p = self.progress
        with p.lock:
            if all(plan["plan_id"] != msg.plan_id for plan in p.plans):
                p.plans.append({"plan_id": msg.plan_id, "wall_s": p.wall(),
                                "n_assigned": int(msg.n_assigned), "status": int(msg.status),
                                "solve_s": float(msg.solve_s)})

    def close(self) -> None:
        self.ros.close()


def progress_line(config: RunConfig, p: Progress) -> str:
    first = config.horizon_at(0)
    total = config.simulation.days * first.duration_s
    with p.lock:
        clock, results = p.clock_s, p.results
        ids = [plan["plan_id"] for plan in p.plans]
    if clock != clock:  # NaN: no /clock yet
        where = "waiting for /clock"
    else:
        stamp = time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime(clock))
        where = f"sim {stamp} {100.0 * min(max(clock - first.start, 0.0) / total, 1.0):5.1f}%"
    days = day_plans(config)
    replans = sum(i not in days for i in ids)
    return (f"[{p.wall():6.1f} s] {where} | plans {len(ids) - replans}/{config.simulation.days}"
            f"{f' + {replans} re-plans' if replans else ''} | results {results}")


def day_plans(config: RunConfig) -> dict[str, int]:
    """Each day's first plan id -> the day (a plan id not here is a re-plan)."""
    return {plan_id_for(config.horizon_at(d)): d for d in range(config.simulation.days)}


def plan_timings(config: RunConfig, p: Progress) -> list[dict[str, object]]:
    """Each plan; a day's first with the wall time from its horizon's start on /clock to it.

    A re-plan (``day`` None) is decided and held for on the clock: no such latency.
    """
    days, out = day_plans(config), []
    for plan in p.plans:
        day = days.get(str(plan["plan_id"]))
        reached = None if day is None else p.reached_wall_s.get(day)
        latency = None if reached is None else max(0.0, float(plan["wall_s"]) - reached)
        out.append({**plan, "day": day,
                    "horizon_start": None if day is None else config.horizon_at(day).start,
                    "horizon_reached_wall_s": reached, "plan_after_horizon_start_s": latency})
    return out


def log_tail(path: Path, lines: int = 15) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()[-lines:]
    except OSError:
        return ""
    return "\n".join(f"    {line}" for line in text)


class Night:
    """One supervised run: start, watch, stop; see the module docstring."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.overrides = overrides_of(args)
        self.config = load_config(args, self.overrides[len(args.overrides):])
        self.folder = run_folder(args.out)
        env_domain = os.environ.get("ROS_DOMAIN_ID", "")
        self.domain_id = (args.domain_id if args.domain_id is not None
                          else int(env_domain) if env_domain.isdigit() else DEFAULT_DOMAIN_ID)
        self.environ = child_environment(self.domain_id)
        config_file = str(args.config.resolve()) if args.config else ""
        if args.managed and args.single_process:
            raise InputError("the lifecycle manager brings up node processes; one process "
                             "starts its nodes itself", source="--managed", value="")
        self.specs = process_specs(self.config, config_file, self.overrides, self.folder,
                                   args.speed, args.clock_rate,
                                   None if args.no_bag else self.folder / "bag",
                                   external=args.external, weather=not args.no_weather,
                                   managed=args.managed)
        self.managed = managed_nodes(self.config, args.external) if args.managed else {}
        self.lifecycle: list[dict[str, str]] = []  # every bring-up's outcome, per node
        self.manager = None
        self.start_failed = False  # --managed: the first bring-up failed, the clock never ran
        self.group = ProcessGroup(self.environ, self.folder / "logs")
        self.cuts: list[netns.LinkCut] = []
        processes = {s.name for s in self.specs} | (  # the server too: a kill to survive
            {discovery.PROCESS} if args.discovery == "server" else set())
        self.events = (load_scenario(args.scenario, processes=processes,
                                     telescopes={s.name: [t.name for t in s.telescopes]
                                                 for s in self.config.sites()})
                       if args.scenario else [])
        scripted_cuts = [e for e in self.events if e.action == "cut"]
        if (args.netem or args.cut or scripted_cuts) and args.hosts != "netns":
            raise InputError("a site's link exists only between private hosts: add --hosts "
                             "netns", source="--netem" if args.netem else "--cut",
                             value=(args.netem or args.cut or [scripted_cuts[0].subject])[0])
        self.cuts += [netns.LinkCut(e.subject, e.at_s, e.at_s + float(e.options["for_s"]))
                      for e in scripted_cuts]
        self.monitor: Monitor | None = None
        self.hosts = self._hosts(args) if args.hosts == "netns" else None
        self.discovery = self._discovery_server(args)
        self.server_due_s: float | None = None  # wall s at which an ended server starts again
        # restarts held while the server is down: a client started then bound the server's own
        # UDP port (CI: "port 7004 held by" the restarted global scheduler), and no restart of
        # the server could listen again
        self.after_server: list[Callable[[], None]] = []
        self.progress = Progress()
        self.restart_policy = RestartPolicy()
        self.stop_signal: int | None = None
        h = self.config.horizon_at(0)
        sim_s = self.config.simulation.days * h.duration_s
        # the sim clock validates --speed itself (its parameter range); here just no nonsense
        # generous: on a loaded machine the drivers lag the clock and start-up is slow
        self.timeout_s = args.timeout or 300.0 + 5.0 * sim_s / (args.speed if args.speed > 0
                                                              else 1.0)

    def _hosts(self, args: argparse.Namespace) -> netns.NetnsHosts:
        if args.single_process:
            raise InputError("one process cannot span hosts", source="--hosts", value="netns")
        sites = [s.name for s in self.config.sites()]
        netem = {}
        for item in args.netem:
            site, _, rule = item.partition("=")
            if site not in sites:
                raise InputError(f"unknown site; sites: {', '.join(sites)}", source="--netem",
                                 value=item)
            netem[site] = netns.Netem.parse(rule, f"--netem {site}")
        for item in args.cut:
            site, _, rule = item.partition("=")
            if site not in sites:
                raise InputError(f"unknown site {site!r}; sites: {', '.join(sites)}",
                                 source="--cut", value=item)
            self.cuts.append(netns.LinkCut.parse(site, rule, f"--cut {site}"))
        return netns.NetnsHosts([GLOBAL_HOST, *sites], self.domain_id, self.folder / "hosts",
                                netem)

    def _discovery_server(self, args: argparse.Namespace) -> discovery.DiscoveryServer | None:
        """``--discovery server``: on 127.0.0.1, or the global host's address (None: SIMPLE)."""
        if args.discovery == "simple":
            return None
        if args.single_process:
            raise InputError("one process is one participant: nothing to discover between "
                             "processes", source="--discovery", value=args.discovery)
        address = (self.hosts.hosts[GLOBAL_HOST].address if self.hosts is not None
                   else "127.0.0.1")
        return discovery.DiscoveryServer(address, discovery.server_port(self.domain_id))

    def _on_signal(self, signum: int, _frame: object) -> None:
        self.stop_signal = signum

    def start(self) -> None:
        swept = shm.sweep()
        if swept:
            print(f"cleared {swept} stale Fast DDS shared-memory segment(s) and port mutex(es) of "
                  "killed processes")
        params = self.folder / "params"
        (self.folder / "config.json").write_text(json.dumps(self.config.to_dict(), indent=1))
        if self.args.single_process:
            pairs = [f"{s.executable}={write_params(s, params)}" for s in self.specs]
            cmd = [sys.executable, "-m", "tasched_ros.supervisor.single", *pairs]
            self.group.start("graph", cmd)
            self.global_name = "graph"
            return
        if self.discovery is not None:
            self.start_discovery_server()
        if self.hosts is None and not self.args.exec:
            preload()
        for spec in self.specs:  # at once: participants are created one at a time anyway
            write_params(spec, params)  # (ros/participant.py), whatever else starts
            self.launch(spec, fork=not self.args.exec)
        self.global_name = GLOBAL_PROCESS

    def launch(self, spec: ProcessSpec, *, fork: bool, append: bool = False,
               extra: Sequence[str] = ()) -> None:
        """Start one process of the graph with its params file (written by :meth:`start`)."""
        cmd = node_command(spec, self.folder / "params", extra)
        env = (self.environ if self.discovery is None
               else self.discovery.client_environment(self.environ, spec.whole_graph))
        if self.hosts is not None:
            host = host_of(spec)
            self.group.start(spec.name, self.hosts.command(host, cmd),
                             self.hosts.environment(host, env), append=append,
                             nice=spec.nice)
        elif fork:
            self.group.fork(spec.name, cmd, nice=spec.nice, env=env)
        else:
            self.group.start(spec.name, cmd, env, append=append, nice=spec.nice)

    def start_discovery_server(self, append: bool = False) -> None:
        """Start the night's discovery server (again, with ``append``: its log goes on)."""
        profile = self.folder / "params" / "discovery_server.xml"
        profile.parent.mkdir(parents=True, exist_ok=True)
        cmd = self.discovery.command(executable("fast-discovery-server"), profile)
        if self.hosts is None:
            profile.write_text(discovery.PROFILE)
        else:  # on the global host, UDP on its bridge address only, as its other processes
            profile.write_text(self.hosts.profile(GLOBAL_HOST, discovery.BUILTIN))
            cmd = self.hosts.command(GLOBAL_HOST, cmd)
        self.server_due_s = None
        self.group.start(discovery.PROCESS, cmd, self.discovery.environment(self.environ),
                         append=append)

    def restart_server_later(self, _extra: Sequence[str]) -> None:
        """The ended server starts again once its clients' lease on it ran out (.discovery)."""
        self.server_due_s = self.progress.wall() + discovery.RESTART_DELAY_S

    def when_server_up(self, launch: Callable[[], None]) -> None:
        """``launch`` now, or once the ended discovery server has started again."""
        if self.server_due_s is None:
            launch()
        else:
            self.after_server.append(launch)

    def start_due_server(self) -> None:
        """Start the ended server again once its clients' lease on it ran out (.discovery)."""
        if self.server_due_s is not None and self.progress.wall() >= self.server_due_s:
            self.start_discovery_server(append=True)
            print("tasched-night: discovery_server started again", file=sys.stderr, flush=True)
            held, self.after_server = self.after_server, []
            for launch in held:
                launch()

    def restart_requested(self, name: str, status: int) -> bool:
        """Start the ended ``name`` again if the restart policy allows it (.restarts).

        It comes back as a fresh interpreter (this one has rclpy imported by now, so it cannot
        fork), its log going on in the same file; night.json lists the restart.
        """
        spec = next((s for s in self.specs if s.name == name), None)
        server = name == discovery.PROCESS and self.discovery is not None
        if server and status > 0:  # it could not start: its port, most likely
            port = self.discovery.port
            holders = discovery.udp_port_holders(port)
            print(f"tasched-night: discovery_server exit status {status}; UDP port {port} held "
                  f"by {', '.join(holders) if holders else 'no process (free when looked at)'}",
                  file=sys.stderr, flush=True)
        if (spec is None and not server) or not self.restart_policy.allows(name, status):
            return False
        restart = self.restart_policy.restart(
            self.group, name, status, self.progress.wall(),
            self.restart_server_later if server
            else lambda extra: self.when_server_up(
                partial(self.launch, spec, fork=False, append=True, extra=extra)))
        print(f"tasched-night: {name} {restart.why()}: starting it again", file=sys.stderr,
              flush=True)
        if self.manager is not None and not server:  # it starts unconfigured: bring it up
            threading.Thread(target=self.bring_up, args=(self.managed.get(name, []),),
                             daemon=True).start()
        return True

    def bring_up(self, nodes: Sequence[str]) -> bool:
        """Configure then activate ``nodes`` in stages; every outcome goes into night.json."""
        from .lifecycle import stages

        t0 = time.monotonic()
        outcomes = self.manager.bring_up([n for stage in stages(nodes) for n in stage])
        self.lifecycle += [{**o.as_dict(), "wall_s": round(self.progress.wall(), 2)}
                           for o in outcomes]
        failed = [o for o in outcomes if not o.ok]
        for o in failed:
            print(f"tasched-night: {o.node} did not come up: {o.problem}", file=sys.stderr,
                  flush=True)
        if not failed:
            print(f"tasched-night: {len(outcomes)} managed node(s) active in "
                  f"{time.monotonic() - t0:.1f} s", flush=True)
        return not failed

    def lifecycle_failed(self) -> list[str]:
        """Nodes whose last bring-up failed (a later successful one clears an earlier failure)."""
        last = {o["node"]: o["problem"] for o in self.lifecycle}
        return [node for node, problem in last.items() if problem]

    def watch(self) -> int | None:
        """Until the global scheduler exits; its status, or None if stopped otherwise."""
        if self.hosts is not None:  # the monitor listens from the global host
            self.hosts.enter(GLOBAL_HOST)
            os.environ.update(self.hosts.environment(GLOBAL_HOST, {}))
        for var in (discovery.SERVER_VAR, discovery.SUPER_CLIENT_VAR):  # as its children
            os.environ.pop(var, None)
        if self.discovery is not None:  # the monitor is a client of the night's server
            os.environ.update(self.discovery.client_environment({}))
        starts = [self.config.horizon_at(k).start for k in range(self.config.simulation.days)]
        monitor = self.monitor = Monitor(self.domain_id, self.progress, starts,
                                         clock=not self.managed)
        if self.managed:
            from .lifecycle import LifecycleManager

            timeout = self.args.transition_timeout
            self.manager = LifecycleManager(monitor.ros.node, transition_timeout_s=timeout,
                                            wait_s=timeout)
            if not self.bring_up([n for nodes in self.managed.values() for n in nodes]):
                self.start_failed = True
                monitor.close()
                return None
            monitor.listen_to_clock()  # the last /clock subscriber: the clock starts
        with live_status(quiet=self.args.quiet) as show:
            try:
                return self._wait_for_global(show)
            finally:
                monitor.close()

    def _wait_for_global(self, show: Callable[[str], None]) -> int | None:
        """Poll the children and the clock; show the progress line twice a wall second."""
        last = 0.0
        while self.stop_signal is None:
            exited = {n: s for n, s in self.group.exited().items()
                      if not self.restart_requested(n, s)}
            if self.global_name in exited:
                return exited[self.global_name]
            if exited:
                name, status = next(iter(exited.items()))
                print(f"tasched-night: {name} exited early with status {status}:\n"
                      f"{log_tail(self.folder / 'logs' / f'{name}.log')}", file=sys.stderr)
                return None
            if self.progress.wall() > self.timeout_s:
                print(f"tasched-night: timed out after {self.timeout_s:.0f} s", file=sys.stderr)
                return None
            self.apply_cuts()
            self.fire_due()
            self.start_due_server()
            if self.progress.wall() - last >= 0.5:
                last = self.progress.wall()
                show(progress_line(self.config, self.progress))
            time.sleep(0.1)
        return None

    def night_s(self) -> float:
        """Sim seconds since the first horizon's start (NaN before the first /clock)."""
        return self.progress.clock_s - self.config.horizon_at(0).start

    def apply_cuts(self) -> None:
        """Cut and restore the --cut links as the sim clock passes their instants."""
        t = self.night_s()
        for cut in self.cuts:
            if cut.down_wall_s is None and t >= cut.start_s:
                self.hosts.set_link(cut.host, False)
                cut.down_wall_s = self.progress.wall()
                print(f"tasched-night: {cut.host}'s link cut at sim +{t:.0f} s", flush=True)
            elif cut.up_wall_s is None and cut.down_wall_s is not None and t >= cut.end_s:
                self.hosts.set_link(cut.host, True)
                cut.up_wall_s = self.progress.wall()
                print(f"tasched-night: {cut.host}'s link back at sim +{t:.0f} s", flush=True)

    def fire_due(self) -> None:
        """Fire the --scenario events whose instant the sim clock has passed, in order."""
        t = self.night_s()
        for event in self.events:
            if event.fired_wall_s is None and t >= event.at_s:
                event.fired_wall_s = round(self.progress.wall(), 2)
                event.outcome = self.fire(event)
                print(f"tasched-night: scenario +{event.at_s:.0f} s {event.action} "
                      f"{event.subject}: {event.outcome}", flush=True)

    def fire(self, event: Event) -> str:
        """Do what ``event`` says through the graph's own interfaces; what came of it."""
        from tasched_interfaces.msg import TelescopeStatus
        from tasched_interfaces.srv import SetTelescopeState, SubmitTarget

        from ..ros.harness import RosTimeout
        from ..ros.timeconv import to_time_msg

        if event.action == "kill":
            child = next((c for c in self.group.children
                          if c.name == event.subject and c.proc.poll() is None), None)
            if child is None:
                return "not running"
            os.kill(child.proc.pid, signal.SIGKILL)
            return f"SIGKILL sent to pid {child.proc.pid}"
        if event.action == "cut":
            return f"link down until +{event.at_s + float(event.options['for_s']):.0f} s"
        ros = self.monitor.ros
        try:
            if event.action == "target":
                now = self.progress.clock_s
                end = (now + float(event.options["window_s"]) if "window_s" in event.options
                       else next((h.end for h in map(self.config.horizon_at,
                                                     range(self.config.simulation.days))
                                  if h.end > now), now + 3600.0))
                answer = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                                  SubmitTarget.Request(**event.options["request"],
                                                       window_start=to_time_msg(now),
                                                       window_end=to_time_msg(end)),
                                  timeout=30.0)
                return (f"accepted as {answer.target_id}" if answer.accepted
                        else answer.reason or "refused")
            site, tel = event.subject.split("/")
            state = TelescopeStatus.FAULT if event.action == "fault" else TelescopeStatus.IDLE
            answer = ros.call(SetTelescopeState, names.set_state_service(site, tel),
                              SetTelescopeState.Request(
                                  site=site, telescope=tel, state=state,
                                  reason=str(event.options.get("reason", "scenario"))),
                              timeout=10.0)
            return "done" if answer.success else f"refused: {answer.reason}"
        except RosTimeout as exc:
            return f"no answer: {exc}"

    def record(self, status: int | None) -> None:
        p = self.progress
        night = {
            "domain_id": self.domain_id, "single_process": bool(self.args.single_process),
            "speed": self.args.speed, "wall_s": p.wall(), "global_status": status,
            "interrupted_by": self.stop_signal, "first_clock_wall_s": p.first_clock_wall_s,
            "results_seen": p.results, "plans": plan_timings(self.config, p),
            "restarts": [asdict(r) for r in self.restart_policy.restarts],
            "cuts": [asdict(c) for c in self.cuts],
            "lifecycle": self.lifecycle if self.managed else None,
            "discovery_server": self.discovery.locator if self.discovery else None,
            "hosts": ({h.name: {"netns": h.netns, "address": h.address,
                                "netem": asdict(self.hosts.netem[h.name])
                                if h.name in self.hosts.netem else None}
                       for h in self.hosts.hosts.values()} if self.hosts else None),
            "processes": {c.name: {"pid": c.proc.pid, "cmd": c.proc.args,
                                   "status": c.proc.returncode} for c in self.group.children},
        }
        (self.folder / "night.json").write_text(json.dumps(night, indent=1))
        if self.events:
            (self.folder / "scenario.json").write_text(
                json.dumps([asdict(e) for e in self.events], indent=1))

    def run(self) -> int:
        previous = {sig: signal.signal(sig, self._on_signal)
                    for sig in (signal.SIGINT, signal.SIGTERM)}
        print(f"tasched-night: {len(self.config.sites())} sites, "
              f"{sum(s.n_telescopes for s in self.config.sites())} telescopes, "
              f"{self.config.simulation.days} horizon(s) of {self.config.horizon.hours:g} h, "
              f"speed {self.args.speed:g}, ROS_DOMAIN_ID={self.domain_id}, "
              f"{'one process' if self.args.single_process else f'{len(self.specs)} processes'}"
              f" -> {self.folder}", flush=True)
        hosts = self.hosts if self.hosts is not None else contextlib.nullcontext()
        try:
            with hosts:
                try:
                    self.start()
                    status = self.watch()
                finally:
                    grace = 0.0 if self.stop_signal is not None else self.args.grace
                    self.group.stop(grace_s=max(grace, 1.0))
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        self.record(status)
        not_up = self.lifecycle_failed()
        if self.start_failed:
            print(f"tasched-night: the night did not start: {', '.join(not_up)} did not come up "
                  f"(night.json 'lifecycle'; logs in {self.folder / 'logs'})", file=sys.stderr)
            return EXIT_NOT_ACTIVATED
        if self.stop_signal is not None:
            print(f"tasched-night: stopped by signal {self.stop_signal}; every process ended "
                  f"(logs in {self.folder / 'logs'})", file=sys.stderr)
            return EXIT_INTERRUPTED
        if status != 0:
            if status is not None:
                log = self.folder / "logs" / f"{self.global_name}.log"
                print(f"tasched-night: the global scheduler exited with status {status}:\n"
                      f"{log_tail(log)}", file=sys.stderr)
            return EXIT_FAILED
        rows = table_rows(read_summary(self.folder))  # the global scheduler wrote them
        print(progress_line(self.config, self.progress))
        print_table(rows)
        accounts = accounting.account(self.folder / "ledger.sqlite")
        (self.folder / "losses.json").write_text(json.dumps(accounting.as_json(accounts),
                                                            indent=1))
        for line in accounting.describe(accounts):
            print(f"tasched-night: {line}", file=sys.stderr)
        print(f"run folder: {self.folder} (ledger.sqlite, summary.json, summary.md, "
              f"plan_statistics.json, night.json, params/, logs/"
              f"{'' if self.args.no_bag else ', bag/'}, losses.json)")
        if not self.args.no_report:
            from ..record.report.cli import try_report  # matplotlib: only when reporting

            print(try_report(self.folder))
        if not_up:
            print(f"tasched-night: {', '.join(not_up)} did not come up again after a restart",
                  file=sys.stderr)
            return EXIT_NOT_ACTIVATED
        return EXIT_SITE_LOST if any(a.silent for a in accounts) else 0


@guarded
def main(argv: list[str] | None = None) -> int:
    """Run one simulated night through the node graph (see the module docstring)."""
    return Night(parse_args(argv)).run()


if __name__ == "__main__":
    raise SystemExit(main())
