"""A deliberately broken weather station, for the conformance kit's own tests.

It publishes only every other slot, so the kit must fail exactly ``once_a_slot``.
Run: ``python -m tasched_ros.testing.broken_weather --ros-args -p use_sim_time:=true ...``.
"""

from __future__ import annotations

from collections.abc import Sequence

from tasched_ros.core.model import Horizon
from tasched_ros.nodes.weather import Weather
from tasched_ros.ros.runner import run_nodes


class BrokenWeather(Weather):
    """The weather node, silent in odd slots."""

    def publish(self, horizon: Horizon, slot: int, repeat: bool = False) -> None:
        if slot % 2 == 0:
            super().publish(horizon, slot, repeat)


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [BrokenWeather()], args)


if __name__ == "__main__":
    raise SystemExit(main())
