"""An instant the core holds crosses the wire and comes back as the very same float.

The offline run and the node graph must plan from identical histories: a result's start and
end one ulp apart (the graph's read back from ``builtin_interfaces/Time``, the offline run's
not) moved a tie of the min-cost flow, and a 20-site night's re-plan differed from offline.
"""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from tasched_ros.core.model import Fault, ObservationRecord, Outcome, on_ns_grid
from tasched_ros.ros.convert import record_from_msg, record_to_msg
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg

# the int32 seconds of a ROS time; the nights of this project are at ~1.77e9
instants = st.floats(min_value=0.0, max_value=2.0**31 - 1.0, allow_nan=False)


@given(instants)
def test_the_grid_is_what_a_time_message_gives_back_and_is_idempotent(t):
    back = from_time_msg(to_time_msg(t))
    assert on_ns_grid(t) == back
    assert on_ns_grid(back) == back
    assert from_time_msg(to_time_msg(back)) == back
    assert abs(back - t) <= 1e-6


@given(st.floats(min_value=0.0, max_value=2.0**31 - 86401.0),
       st.floats(min_value=0.0, max_value=86400.0))
def test_a_record_and_a_fault_survive_the_wire_bit_for_bit(start, duration):
    record = ObservationRecord("p/s/b000/f1/t1", "p/s/b000/f1", 1, "s", "t1", start,
                               start + duration, Outcome.COMPLETED, airmass=1.2,
                               seeing_arcsec=1.0, sky_mag_arcsec2=21.0, m5=22.5)
    assert record_from_msg(record_to_msg(record)) == record
    fault = Fault("s", "t1", start, start + duration)
    assert from_time_msg(to_time_msg(fault.start)) == fault.start
    assert from_time_msg(to_time_msg(fault.end)) == fault.end
