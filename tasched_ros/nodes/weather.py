"""``/weather``: SiteConditions of many sites at every slot boundary of the ROS clock.

With ``simulation.weather`` the values are the simulator's trace of the same day and seed
(:func:`simulate_weather`), else the clear default (dome open, no cloud, median seeing).

While ROS time holds (the sim clock waits at a horizon start, a modelled event or a re-plan),
the last slot's reports go out again once a wall second: a driver takes a station silent for its
``weather_timeout_s`` (10 s) as down and stops waiting for each slot's report, and a hold can
last longer (20 s when a site is late; seen in a 5-site soak once the repeats were dropped: every
driver gave up at each 20 s hold). The repeats are the station's sign of life.

A reader that matches a site's topic late gets that site's recent reports again (the horizon's
last ``SITE_CONDITIONS_QOS.depth`` slots, in order): they are volatile, so a node that matched
after they were sent -- a site process or driver still starting when the clock reached the
horizon start -- would otherwise hear its dome state only at the next slot. A site scheduler so
left the clock, holding at a dome closing until every site took it in, waiting its full
``site_report_timeout_s`` (20 s; 2 of 4 runs of test_weather_night.py), and a driver judged its
first visits under the default sky (a weather night's first record differing from offline in
its quality; CI, 1 run in ~10). The others on the topic ignore what they already took in. More
than one report a slot is allowed (docs/interfaces.md).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from functools import partial

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from tasched_interfaces.msg import SiteConditions

from tasched_ros.core.model import Horizon
from tasched_ros.core.world.weather import WeatherTrace, simulate_weather
from tasched_ros.nodes.common import (
    OK,
    TICK_S,
    Diagnostics,
    declare_run_config,
    declare_strings,
    horizon_of,
    now_s,
    steady_timer,
)
from tasched_ros.ros import names, qos
from tasched_ros.ros.event_handlers import WithoutEventHandlers
from tasched_ros.ros.params import ParameterError
from tasched_ros.ros.runner import run_nodes
from tasched_ros.ros.timeconv import to_time_msg

HELD_REPEAT_S = 1.0  # wall seconds between looks at a held ROS time (and repeats while held)


class Weather(WithoutEventHandlers, Node):
    """Weather station(s); see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(names.WEATHER_NODE, **kwargs)
        self.config = declare_run_config(self, ("inputs", "horizon", "weather", "simulation"))
        known = [s.name for s in self.config.sites()]
        self.site_names = declare_strings(self, "sites", "sites to publish ([] = all)") or known
        unknown = sorted(set(self.site_names) - set(known))
        if unknown:
            raise ParameterError(self.get_name(), "sites", f"unknown site(s) {unknown}")
        self.pubs = {
            s: self.create_publisher(
                SiteConditions, names.site_conditions_topic(s), qos.SITE_CONDITIONS_QOS,
                event_callbacks=PublisherEventCallbacks(
                    matched=partial(self.on_matched, s), use_default_callbacks=False),
            )
            for s in self.site_names
        }
        self.traces: dict[float, WeatherTrace] = {}
        self.last_slot = -1.0
        # the horizon's slots published last, oldest first: what a late reader is sent again
        self.recent: deque[tuple[Horizon, int]] = deque(maxlen=qos.SITE_CONDITIONS_QOS.depth)
        self.seen_now = -1.0  # ROS time at the last look of repeat_while_held
        self.n_published = self.n_resent = self.n_repeated = 0
        self.timer = self.create_timer(TICK_S, self.tick)
        self.held_timer = steady_timer(self, HELD_REPEAT_S, self.repeat_while_held)
        self.diagnostics = Diagnostics(self, self.diagnose)

    def tick(self) -> None:
        """Every slot the clock reached since the last tick, in order, each once.

        A clock step can cross several slots, and a horizon's end: the slots it skipped are
        published too, those of the previous horizon first (a 5000x step is 500 s, so it
        jumped a horizon's last slot about every other day: drivers then judged that slot's
        visits under the slot before's sky, where the offline run had its own).
        """
        now = now_s(self)
        horizon = horizon_of(self.config, now)
        if now < horizon.start:
            return
        if 0 <= self.last_slot < horizon.start:  # a new horizon: the old one's rest first
            previous = horizon_of(self.config, self.last_slot)
            self.catch_up(previous, previous.n_slots - 1)
            self.recent.clear()
        self.catch_up(horizon, int((now - horizon.start) // horizon.slot_s))

    def catch_up(self, horizon: Horizon, slot: int) -> None:
        """Publish ``horizon``'s slots after the last one published, up to ``slot``."""
        if self.last_slot >= horizon.start:
            first = int(round((self.last_slot - horizon.start) / horizon.slot_s)) + 1
        else:  # a horizon after a published one: from its start; the first: from the clock's
            first = 0 if self.last_slot >= 0 else slot
        for k in range(first, slot + 1):
            self.publish(horizon, k)

    def repeat_while_held(self) -> None:
        """The last slot's reports again when ROS time has not moved for a wall second."""
        now = now_s(self)
        moved, self.seen_now = now != self.seen_now, now
        if moved or not self.recent:
            return
        horizon, slot = self.recent[-1]
        start = horizon.start + slot * horizon.slot_s
        if start <= now < start + horizon.slot_s:  # ROS time still in that slot
            self.publish(horizon, slot, repeat=True)

    def publish(self, horizon: Horizon, slot: int, repeat: bool = False) -> None:
        """Every site's report of ``slot``; kept for a late reader (unless a repeat)."""
        for i, site in enumerate(self.site_names):
            self.pubs[site].publish(self.report(horizon, slot, i))
        if repeat:
            self.n_repeated += 1
            return
        self.last_slot = horizon.start + slot * horizon.slot_s
        self.recent.append((horizon, slot))
        self.n_published += 1

    def on_matched(self, site: str, info) -> None:
        """A new reader of ``site``'s topic: the horizon's recent reports again (docstring)."""
        if info.current_count_change <= 0:
            return
        i = self.site_names.index(site)
        for horizon, slot in self.recent:
            self.pubs[site].publish(self.report(horizon, slot, i))
        self.n_resent += len(self.recent)

    def trace(self, horizon: Horizon) -> WeatherTrace | None:
        cfg = self.config
        if not cfg.simulation.weather:
            return None
        if horizon.start not in self.traces:
            day = round((horizon.start - cfg.horizon_at(0).start) / horizon.duration_s)
            self.traces = {
                horizon.start: simulate_weather(
                    self.site_names, horizon, cfg.weather, cfg.simulation.seed + day
                )
            }
        return self.traces[horizon.start]

    def report(self, horizon: Horizon, slot: int, i: int) -> SiteConditions:
        """The report of the ``i``-th site for ``slot`` of ``horizon``, stamped at its start."""
        w, site, trace = self.config.weather, self.site_names[i], self.trace(horizon)
        msg = SiteConditions(
            site=site,
            dome_open=True,
            cloud_fraction=0.0,
            seeing_arcsec=w.seeing_median_arcsec,
            wind_speed_m_s=w.wind_mean_m_s,
            humidity_percent=w.humidity_mean,
        )
        if trace is not None:
            msg.dome_open = bool(trace.dome_open[i, slot])
            msg.cloud_fraction = float(trace.cloud_fraction[i, slot])
            msg.seeing_arcsec = float(trace.seeing_arcsec[i, slot])
            msg.wind_speed_m_s = float(trace.wind_speed_m_s[i, slot])
            msg.humidity_percent = float(trace.humidity_percent[i, slot])
        msg.header.stamp = to_time_msg(horizon.start + slot * horizon.slot_s)
        msg.header.frame_id = site
        return msg

    def diagnose(self):
        return (
            OK,
            f"{len(self.site_names)} site(s)",
            {"slots_published": self.n_published, "repeated_while_held": self.n_repeated,
             "resent_to_late_readers": self.n_resent,
             "simulated": self.config.simulation.weather},
        )


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-weather``."""
    return run_nodes(lambda: [Weather()], args)


if __name__ == "__main__":
    raise SystemExit(main())
