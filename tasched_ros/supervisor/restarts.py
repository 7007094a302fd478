"""Which ended processes of a night start again: the one restart policy of every supervisor.

``tasched-night`` and the graph benches (``bench/graph_bench.py``) both run the night's
processes in a :class:`~.procgroup.ProcessGroup`. A site process that judges itself deaf exits
:data:`~tasched_ros.ros.liveness.EXIT_RESTART` and counts on its supervisor to start it again;
a bench that did not would measure a graph ``tasched-night`` heals, so both ask this policy.

Started again, once per process and cause: a scheduler's process (a site process or the global
scheduler: it resumes the night from its ledger, the sites re-send what they stored) that asked
for it or was killed by a signal; any other process of the night that asked for it -- the
clock, the weather and the recorder ask only when their participant's creation hung, before
their night began -- but not one killed otherwise, which would start its night over. Asking is
exit status 75 (:data:`~tasched_ros.ros.liveness.EXIT_RESTART`) or the end by the process's own
alarm (SIGALRM, ros/participant.py: a hang in C++ cannot exit by itself). A night's discovery
server starts again
whenever it ends (:data:`SERVER_RESTARTS`). How to start it (fork, exec, on which host) is
the supervisor's: it passes :meth:`RestartPolicy.restart` a ``launch`` callable.
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from ..ros.liveness import EXIT_RESTART
from . import shm
from .discovery import PROCESS as DISCOVERY_PROCESS
from .procgroup import ProcessGroup

#: A site process that heard neither clock nor heartbeat for this many wall seconds (and got
#: no answer to a plan pull) exits EXIT_RESTART; it is started again, once (ros/liveness.py).
DEAF_AFTER_S = 10.0
#: The global scheduler's process name (its log file, its restarts).
GLOBAL_PROCESS = "global_scheduler"
#: A night's discovery server (``--discovery server``) starts again whenever it ends -- it
#: holds nothing a restart loses: its clients announce themselves to it again -- up to this
#: many times a night (not a crash loop for ever).
SERVER_RESTARTS = 5


def asked(status: int) -> bool:
    """Whether a process that ended with ``status`` asked to be started again (see the module)."""
    return status in (EXIT_RESTART, -signal.SIGALRM)


@dataclass(frozen=True)
class Restart:
    """One process started again: its name, the exit status that ended it, when (wall s)."""

    process: str
    status: int
    wall_s: float

    @property
    def killed(self) -> bool:
        """Ended by a signal (status -N), its own alarm included."""
        return self.status < 0

    def why(self) -> str:
        """The cause, as an operator reads it after the process name."""
        if self.status == -signal.SIGALRM:
            return "hung in its participant's creation (ended by its own alarm, SIGALRM)"
        return (f"was killed by signal {-self.status}" if self.killed
                else f"asked for a restart (exit status {self.status})")


@dataclass
class RestartPolicy:
    """The restarts done so far, and so which ones are still allowed (see the module)."""

    restarts: list[Restart] = field(default_factory=list)

    def allows(self, name: str, status: int) -> bool:
        """Whether the process ``name``, ended with ``status``, starts again now."""
        if name == DISCOVERY_PROCESS:
            return sum(r.process == name for r in self.restarts) < SERVER_RESTARTS
        killed = status < 0
        scheduler = name.startswith("site_") or name == GLOBAL_PROCESS
        return ((asked(status) or (killed and scheduler))
                and not any(r.process == name and r.killed == killed for r in self.restarts))

    def restart(self, group: ProcessGroup, name: str, status: int, wall_s: float,
                launch: Callable[[Sequence[str]], None]) -> Restart:
        """Start the ended ``name`` again via ``launch(extra ROS arguments)``; the record.

        The caller checked :meth:`allows`. A killed process leaves its shared-memory ports
        behind, which the new participant needs: they are swept first. A global scheduler
        started again mid-night knows the clock runs, so it gets ``deaf_after_s``: should its
        new participant hear nothing, it asks again (docs/operations.md, "A process dies").
        """
        group.forget(name)
        restart = Restart(name, status, round(wall_s, 2))
        self.restarts.append(restart)
        if restart.killed:
            shm.sweep(min_age_s=1.0)
        launch(["-p", f"deaf_after_s:={DEAF_AFTER_S}"] if name == GLOBAL_PROCESS else [])
        return restart
