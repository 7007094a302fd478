"""Config sections refuse bad values by name."""

from dataclasses import dataclass

import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.settings import load_section, setting
from tasched_ros.core.planning.milp import MilpConfig
from tasched_ros.core.site.dispatch import DispatchConfig
from tasched_ros.core.sky.visibility import VisibilityConfig


@dataclass(frozen=True)
class Demo:
    alt_min_deg: float = setting(30.0, "minimum altitude", lo=0.0, hi=90.0)
    n_reserve: int = setting(2, "reserve tasks", lo=0)
    solver: str = setting("cbc", "backend", choices=("cbc", "highs"))
    enabled: bool = setting(True, "switch")


def test_defaults_and_coercion():
    d = load_section(Demo, {"alt_min_deg": 45, "n_reserve": 3.0}, "cfg.yaml")
    assert d == Demo(alt_min_deg=45.0, n_reserve=3)
    assert isinstance(d.alt_min_deg, float) and isinstance(d.n_reserve, int)


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"alt_min_deg": 95}, "alt_min_deg: 95.0 is outside [0.0, 90.0]"),
        ({"alt_min_deg": float("nan")}, "finite"),
        ({"n_reserve": 1.5}, "integer"),
        ({"solver": "gurobi"}, "'gurobi' is not one of cbc, highs"),
        ({"enabled": "yes"}, "true/false"),
        ({"alt_min": 3}, "unknown key 'alt_min'"),
    ],
)
def test_bad_values_are_named(data, needle):
    with pytest.raises(InputError, match=None) as err:
        load_section(Demo, data, "cfg.yaml")
    assert needle in str(err.value)
    assert str(err.value).startswith("cfg.yaml")


@pytest.mark.parametrize(("build", "match"), [
    (lambda: MilpConfig(mip_gap=5.0), "MilpConfig.mip_gap"),
    (lambda: DispatchConfig(n_reserve=-3), "DispatchConfig.n_reserve"),
    (lambda: VisibilityConfig(moon_up="sideways"), "VisibilityConfig.moon_up"),
    (lambda: MilpConfig(time_limit_s=float("nan")), "MilpConfig.time_limit_s"),
])
def test_sections_built_in_code_are_validated(build, match):
    with pytest.raises(InputError, match=match):
        build()
