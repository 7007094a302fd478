"""The run configuration: shipped defaults load, overrides validate, bad sections are named."""

import pytest

from tasched_ros.core.config import load_run_config, parse_utc
from tasched_ros.core.errors import InputError


def test_shipped_config_loads_inputs_and_horizon():
    cfg = load_run_config(overrides=["inputs.site_set=n5", "inputs.fields=50"])
    assert [s.name for s in cfg.sites()] == ["subaru", "tug", "mwa", "alma", "xinglong"]
    assert len(cfg.fields()) == 50
    h0, h1 = cfg.horizon_at(0), cfg.horizon_at(1)
    assert h0.start == parse_utc("2026-03-20T12:00:00Z", "t") and h1.start - h0.start == 86400
    assert (h0.n_slots, h0.n_blocks) == (288, 48)


@pytest.mark.parametrize(("override", "needle"), [
    ("milp.time_limit_s=-1", "milp: time_limit_s: -1.0 is outside"),
    ("planner.x=1", "unknown section 'planner'"),
    ("visibility.min_alt=3", "unknown key 'min_alt'"),
    ("horizon.start=yesterday", "not an ISO 8601 time: 'yesterday'"),
    ("milp", "expected section.key=value"),
])
def test_bad_overrides_are_named(override, needle):
    with pytest.raises(InputError) as err:
        load_run_config(overrides=[override]).horizon_at(0)
    assert needle in str(err.value)


def test_bad_file_is_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("milp: [1, 2\n")
    with pytest.raises(InputError, match="bad.yaml: not valid YAML"):
        load_run_config(bad)
