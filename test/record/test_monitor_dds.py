"""tasched-monitor as a process sees what a publisher on its ROS domain says, over DDS."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

from tasched_interfaces.msg import SiteConditions, TelescopeQueue, TelescopeStatus

from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness

MONITOR = Path(sys.executable).parent / "tasched-monitor"


def test_monitor_process_shows_a_publishers_status(ros_domain_id):
    with RosHarness("fake_site", domain_id=ros_domain_id) as ros:
        status_pub = ros.node.create_publisher(
            TelescopeStatus, names.status_topic("site_a", "t1"), qos.TELESCOPE_STATUS_QOS)
        queue_pub = ros.node.create_publisher(
            TelescopeQueue, names.queue_topic("site_a", "t1"), qos.TELESCOPE_QUEUE_QOS)
        weather_pub = ros.node.create_publisher(
            SiteConditions, names.site_conditions_topic("site_a"), qos.SITE_CONDITIONS_QOS)
        queue_pub.publish(TelescopeQueue(site="site_a", telescope="t1", plan_id="plan-x",
                                         revision=2))
        stop = threading.Event()

        def publish() -> None:  # like a driver: status at least every few seconds
            while not stop.is_set():
                status_pub.publish(TelescopeStatus(site="site_a", telescope="t1", state=2,
                                                   current_task_id="task-42", queue_revision=2))
                weather_pub.publish(SiteConditions(site="site_a", dome_open=True,
                                                   cloud_fraction=0.25, seeing_arcsec=0.9,
                                                   wind_speed_m_s=4.0, humidity_percent=30.0))
                stop.wait(0.5)

        thread = threading.Thread(target=publish, daemon=True)
        thread.start()
        try:
            proc = subprocess.run(
                [str(MONITOR), "--once", "--wait", "8", "--domain-id", str(ros_domain_id),
                 "--expect", "--set", "inputs.site_set=n2"],
                capture_output=True, text=True, timeout=120, check=False)
        finally:
            stop.set()
            thread.join()
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    mine = [line for line in lines if "site_a" in line and "t1" in line]
    assert mine, proc.stdout
    assert "EXPOSING" in mine[0] and "task-42" in mine[0] and "rev 2/2" in mine[0], mine[0]
    site_row = next(line for line in lines if "site_a" in line and "open; cloud 0.25" in line)
    assert "SILENT" not in site_row
    # the config's sites never spoke: listed, flagged
    assert any("subaru" in line and "SILENT" in line for line in lines), proc.stdout
    assert "3 sites, 2 silent" in lines[0], lines[0]
