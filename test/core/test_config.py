"""The run configuration: shipped defaults load, overrides validate, bad sections are named."""

from datetime import datetime, timezone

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


NOON_UTC = datetime(2026, 4, 2, 12, tzinfo=timezone.utc).timestamp()


@pytest.mark.parametrize(("value", "expected"), [
    ("2026-04-02T12:00:00Z", NOON_UTC),  # YAML reads it as a datetime, not a string
    ("2026-04-02 14:00:00+02:00", NOON_UTC),
    ("2026-04-02T12:00:00", NOON_UTC),  # no zone: UTC
    ("2026-04-02", NOON_UTC - 12 * 3600),  # a YAML date: midnight UTC
    ("'2026-04-02T12:00:00Z'", NOON_UTC),  # quoted: a string, as before
])
def test_horizon_start_is_accepted_however_yaml_types_it(tmp_path, value, expected):
    assert load_run_config(overrides=[f"horizon.start={value}"]).horizon_at(0).start == expected
    config = tmp_path / "run.yaml"
    config.write_text(f"horizon:\n  start: {value}\n  hours: 6\n")
    assert load_run_config(config).horizon_at(1).start == expected + 6 * 3600


def test_a_bad_horizon_start_is_refused_on_loading():
    with pytest.raises(InputError, match="horizon.start: not an ISO 8601 time: 'noon'"):
        load_run_config(overrides=["horizon.start=noon"])
