"""ament_python build of tasched_ros (works with colcon and with plain pip)."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "tasched_ros"


def config_data_files():
    """Install config/**/*.{yaml,csv} under share/tasched_ros/config, keeping the layout."""
    by_dir = {}
    found = [p for ext in ("yaml", "csv")
             for p in glob(os.path.join("config", "**", "*." + ext), recursive=True)]
    for path in sorted(found):
        target = os.path.join("share", package_name, os.path.dirname(path))
        by_dir.setdefault(target, []).append(path)
    return sorted(by_dir.items())


# Console scripts: `<command> = <module>:<function>`. Node entry points take ROS args
# (`--ros-args --params-file ...`). Keep this list sorted and add new commands here.
console_scripts = [
    "tasched-bag = tasched_ros.cli.bag:main",
    "tasched-bag-recorder = tasched_ros.nodes.bag_recorder:main",
    "tasched-conformance = tasched_ros.conformance.cli:main",
    "tasched-experiment = tasched_ros.experiments.cli:main",
    "tasched-global-scheduler = tasched_ros.nodes.global_scheduler:main",
    "tasched-lifecycle = tasched_ros.supervisor.lifecycle_cli:main",
    "tasched-monitor = tasched_ros.record.monitor.cli:main",
    "tasched-night = tasched_ros.supervisor.night:main",
    "tasched-plan = tasched_ros.cli.plan:main",
    "tasched-replay = tasched_ros.cli.replay:main",
    "tasched-report = tasched_ros.record.report.cli:main",
    "tasched-sim-clock = tasched_ros.nodes.sim_clock:main",
    "tasched-simulate = tasched_ros.cli.simulate:main",
    "tasched-site = tasched_ros.nodes.site_process:main",
    "tasched-site-scheduler = tasched_ros.nodes.site_scheduler:main",
    "tasched-telescope-driver = tasched_ros.nodes.telescope_driver:main",
    "tasched-weather = tasched_ros.nodes.weather:main",
]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    package_data={package_name + ".experiments": ["paper_tables.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        *config_data_files(),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="tasched_ros maintainers",
    maintainer_email="tasched-maintainers@example.org",
    description="Multilevel scheduling of a survey-telescope array on ROS 2 Jazzy.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": console_scripts},
)
