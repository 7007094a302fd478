"""A deliberately broken driver, for the conformance kit's own tests.

It makes two mistakes a driver author easily makes, and the kit must name exactly those
rules (``new_epoch_taken``, ``finished_not_repeated``): it compares queue revisions without
their epoch, so a restarted site scheduler's queues are ignored, and it forgets which tasks it
ran whenever a queue replaces its own, so a finished task repeated as history runs again.
Run: ``python -m tasched_ros.testing.broken_driver --ros-args -r __ns:=/<site>/<tel> ...``.
"""

from __future__ import annotations

from collections.abc import Sequence

from tasched_interfaces.msg import TelescopeQueue

from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.ros.runner import run_nodes


class BrokenDriver(TelescopeDriver):
    """The mock driver with the two mistakes of the module docstring."""

    def on_queue(self, msg: TelescopeQueue) -> None:
        if msg.revision > self.revision:
            self.session.done.clear()  # mistake 2: what ran is forgotten with every new queue
        self.epoch = msg.epoch  # mistake 1: only the revision decides
        super().on_queue(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [BrokenDriver()], args)


if __name__ == "__main__":
    raise SystemExit(main())
