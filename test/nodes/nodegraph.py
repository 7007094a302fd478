"""Helpers of the node tests: params of a node under test, a probe graph with a fake /clock,
a small SitePlan."""

from __future__ import annotations

from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import SchedulingBlock, SitePlan, SkyField

from tasched_ros.core.config import load_run_config
from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness
from tasched_ros.ros.timeconv import to_time_msg

OVERRIDES = ["inputs.site_set=n2", "inputs.fields=50", "horizon.hours=3"]
CONFIG = load_run_config(None, OVERRIDES)
HORIZON = CONFIG.horizon_at(0)
SITE = CONFIG.sites()[0]


def node_params(*extra: Parameter, sim_time: bool = True) -> list[Parameter]:
    params = [Parameter("overrides", Parameter.Type.STRING_ARRAY, OVERRIDES), *extra]
    return params + ([Parameter("use_sim_time", value=True)] if sim_time else [])


class Graph:
    """The probe harness plus nodes under test spun by its executor, and a settable clock."""

    def __init__(self, ros: RosHarness) -> None:
        self.ros = ros
        self.nodes = []
        self.clock_pub = ros.node.create_publisher(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)

    def add(self, factory, *args, **kwargs):
        node = factory(*args, context=self.ros.context, **kwargs)
        self.nodes.append(node)
        self.ros.executor.add_node(node)
        return node

    def set_time(self, t: float) -> None:
        self.clock_pub.publish(Clock(clock=to_time_msg(t)))

    def run_clock(self, start: float, until, step_s: float = 20.0, timeout: float = 60.0) -> float:
        """Step the clock from ``start`` until ``until(t)`` is truthy; return the last time."""
        t = start
        self.set_time(t)
        self.ros.wait_for(
            lambda: self.clock_pub.get_subscription_count() >= len(self.nodes),
            10.0,
            "the nodes' /clock subscriptions",
        )

        def step():
            nonlocal t
            if until(t):
                return True
            t += step_s
            self.set_time(t)
            return False

        self.ros.wait_for(step, timeout, "the clock condition")
        return t


def site_plan() -> SitePlan:
    h = HORIZON
    plan = SitePlan(
        site=SITE.name,
        plan_id="plan-test",
        slot_s=h.slot_s,
        block_s=h.block_s,
        horizon_start=to_time_msg(h.start),
        horizon_end=to_time_msg(h.end),
    )
    per = h.slots_per_block
    for k, (ra, dec) in enumerate([(150.0, 20.0), (160.0, 25.0), (170.0, 10.0)]):
        b = 1 + k // 2  # two blocks share block 1: one field per telescope
        plan.blocks.append(
            SchedulingBlock(
                block_id=f"plan-test/b{k}",
                field=SkyField(id=k, ra_deg=ra, dec_deg=dec, priority=1.0),
                site=SITE.name,
                block_index=b,
                start=to_time_msg(h.block_start(b)),
                end=to_time_msg(h.block_start(b + 1)),
                visible_slots=list(range(b * per, (b + 1) * per)),
                priority=1.0,
                score=1.0 - 0.1 * k,
                filter="z",
                exposure_s=30.0,
                n_telescopes=1,
            )
        )
    plan.header.stamp = to_time_msg(h.start)
    return plan
