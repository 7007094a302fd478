"""The core's public API resolves, and the docstring's example runs as written."""

from __future__ import annotations

import tasched_ros.core as core


def test_every_public_name_resolves_to_its_module():
    for name in core.__all__:
        obj = getattr(core, name)
        assert getattr(obj, "__name__", name) == name


def test_the_docstring_example_runs():
    config = core.load_run_config(None, ["inputs.site_set=n2", "inputs.fields=50",
                                         "horizon.hours=6"])
    with core.Ledger(":memory:") as ledger:
        days = list(core.Simulator(config, ledger).run(1))
        stored = len(ledger.observations())
    assert len(days) == 1 and stored == len(days[0].records) > 0
