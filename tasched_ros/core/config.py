"""One run's configuration: every section of ``config/scheduler.yaml`` in one typed object.

The command-line tools and the ROS nodes load the same file, so an offline simulation and a
night through the node graph are configured identically. Overrides (``--set milp.gap=0.01``)
pass through the same validation as the file.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from datetime import datetime, timezone
from functools import cached_property
from pathlib import Path
from typing import Any

import yaml

from .errors import InputError
from .inputs import yaml_text
from .inputs.fields import field_set, load_fields
from .inputs.paths import config_dir
from .inputs.settings import Section, load_section, plain, setting
from .inputs.sites import load_sites
from .model import FieldCatalog, Horizon, Site
from .planning.follow_up import FollowUpConfig
from .planning.horizon_planner import HorizonPlanner
from .planning.milp import MilpConfig
from .planning.replan_config import ReplanConfig
from .site.dispatch import DispatchConfig
from .sky.photometry import QualityConfig, QualityCut
from .sky.visibility import VisibilityConfig
from .survey.feedback import FeedbackConfig
from .telescope.execution import SkyLimits
from .world.faults import FaultConfig
from .world.weather import WeatherConfig


def parse_utc(text: str, source: str) -> float:
    """ISO 8601 instant to POSIX seconds; a time without zone is UTC."""
    try:
        t = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError as err:
        raise InputError(f"not an ISO 8601 time: {text!r}", source=source, value=text) from err
    return (t if t.tzinfo else t.replace(tzinfo=timezone.utc)).timestamp()


@dataclass(frozen=True)
class InputsConfig(Section):
    sites: str = setting("sites/table1.yaml", "site table: a path, or relative to config/")
    site_set: str = setting("n20", "named set in the site table ('' = every site)")
    fields: str = setting("1000", "field file path, or the size of a shipped field set")


@dataclass(frozen=True)
class HorizonConfig(Section):
    start: str = setting("2026-03-20T12:00:00Z", "UTC start of the first horizon (ISO 8601)")
    hours: float = setting(24.0, "horizon length (long-term scheduling coverage)", lo=0.5, hi=240)
    slot_minutes: float = setting(5.0, "time slot length", lo=1.0, hi=60.0)
    block_minutes: float = setting(30.0, "scheduling block length", lo=1.0, hi=240.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        parse_utc(self.start, "horizon.start")  # refused on loading, not at the first plan


@dataclass(frozen=True)
class SimulationConfig(Section):
    days: int = setting(1, "consecutive horizons to simulate", lo=1, hi=3660)
    seed: int = setting(0, "seed of weather, faults and solver", lo=0, hi=2**31 - 1)
    weather: bool = setting(False, "simulate clouds/seeing (else clear, median seeing)")
    ledger: str = setting("", "ledger SQLite path ('' = in memory, or runs/<stamp>/ledger.sqlite)")


SECTIONS: dict[str, type] = {
    "inputs": InputsConfig, "horizon": HorizonConfig, "visibility": VisibilityConfig,
    "milp": MilpConfig, "dispatch": DispatchConfig, "quality": QualityConfig,
    "feedback": FeedbackConfig, "weather": WeatherConfig, "simulation": SimulationConfig,
    "follow_up": FollowUpConfig, "faults": FaultConfig, "replan": ReplanConfig,
}


@dataclass(frozen=True)
class RunConfig:
    inputs: InputsConfig = InputsConfig()
    horizon: HorizonConfig = HorizonConfig()
    visibility: VisibilityConfig = VisibilityConfig()
    milp: MilpConfig = MilpConfig()
    dispatch: DispatchConfig = DispatchConfig()
    quality: QualityConfig = QualityConfig()
    feedback: FeedbackConfig = FeedbackConfig()
    weather: WeatherConfig = WeatherConfig()
    simulation: SimulationConfig = SimulationConfig()
    follow_up: FollowUpConfig = FollowUpConfig()
    faults: FaultConfig = FaultConfig()
    replan: ReplanConfig = ReplanConfig()

    def sky_limits(self, site: Site) -> SkyLimits:
        """What a telescope at ``site`` checks before it exposes (offline and driver alike).

        The survey's limits for survey tasks, the ``follow_up`` relaxation for follow-up tasks.
        """
        return SkyLimits(site, self.visibility, self.follow_up.limits(self.visibility))

    @cached_property
    def planning_quality(self) -> QualityCut | None:
        """The quality cut the planner foresees (``milp.quality_floor``), or ``None``.

        At the median seeing: no altitude passing it is an InputError naming that seeing.
        Built once per config (its floor is a search over altitudes; the planner and the
        planning visibility both read it).
        """
        if not self.milp.quality_floor:
            return None
        cut = QualityCut(self.quality, self.weather.seeing_median_arcsec)
        if math.isinf(cut.floor_deg):
            raise InputError("no altitude passes the quality cut at the median seeing: "
                             "relax quality or set milp.quality_floor false",
                             source="weather.seeing_median_arcsec",
                             value=self.weather.seeing_median_arcsec)
        return cut

    @property
    def planning_visibility(self) -> VisibilityConfig:
        """What the planner counts as observable (``visibility``, raised by the quality floor).

        With ``milp.quality_floor`` the altitude limit is raised to the cut's floor (below it
        no visit passes, moon or not), and the planner drops the slots the moon makes poor
        (:func:`.sky.visibility.drop_poor`). Only the plan sees them; the telescopes' checks,
        the audit and the metrics' observable time keep ``visibility`` (at the shipped 30 deg
        and 1.0" the floor is 23.3 deg: only the moon's part acts).
        """
        cut = self.planning_quality
        if cut is None or cut.floor_deg <= self.visibility.resolved.altitude_limit_deg:
            return self.visibility
        return replace(self.visibility, min_altitude_deg=cut.floor_deg)

    def planner(self, sites: Sequence[Site], fields: FieldCatalog) -> HorizonPlanner:
        """The global planner this config describes: planning visibility and quality, MILP."""
        return HorizonPlanner(tuple(sites), fields, self.planning_visibility, self.milp,
                              self.quality.filter, self.quality.exposure_s,
                              self.planning_quality)

    def sites(self) -> tuple[Site, ...]:
        return load_sites(resolve(self.inputs.sites), set_name=self.inputs.site_set or None)

    def fields(self) -> FieldCatalog:
        spec = self.inputs.fields
        return field_set(int(spec)) if spec.isdigit() else load_fields(resolve(spec))

    def horizon_at(self, day: int = 0) -> Horizon:
        h = self.horizon
        duration = h.hours * 3600.0
        return Horizon(parse_utc(h.start, "horizon.start") + day * duration, duration,
                       h.slot_minutes * 60.0, h.block_minutes * 60.0)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {name: {f.name: plain(getattr(getattr(self, name), f.name)) for f in fields(cls)}
                for name, cls in SECTIONS.items()}


def with_run_folder(config: RunConfig, folder: Path) -> RunConfig:
    """``config`` for a run writing to ``folder``: exported models go to ``folder/models``.

    Only when ``milp.export`` is on and no ``milp.export_dir`` was given; the tools that make a
    run folder (``tasched-simulate``, ``tasched-night``) pass their config through this.
    """
    if config.milp.export == "none" or config.milp.export_dir:
        return config
    return replace(config, milp=replace(config.milp, export_dir=str(folder / "models")))


def resolve(path: str) -> Path:
    """A path as given if it exists, else relative to the shipped config directory."""
    p = Path(path).expanduser()
    return p if p.exists() or p.is_absolute() else config_dir() / p


def load_run_config(path: str | Path | None = None,
                    overrides: Iterable[str] = ()) -> RunConfig:
    """Read a YAML run config (default: the shipped scheduler.yaml) and apply ``key=value``s."""
    source = str(path) if path else str(config_dir() / "scheduler.yaml")
    try:
        data = yaml_text.safe_load(Path(source).read_text()) or {}
    except OSError as err:
        raise InputError(f"cannot read: {err.strerror}", source=source) from err
    except yaml.YAMLError as err:
        raise InputError(f"not valid YAML: {err}", source=source) from err
    return from_mapping(merge(data, overrides), source)


def from_mapping(data: Mapping[str, Any], source: str) -> RunConfig:
    if not isinstance(data, Mapping):
        raise InputError("expected a mapping of sections", source=source, value=data)
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise InputError(f"unknown section {unknown[0]!r}; sections: {', '.join(SECTIONS)}",
                         source=source, value=unknown[0])
    parts = {name: load_section(cls, data.get(name), f"{source}: {name}")
             for name, cls in SECTIONS.items()}
    return RunConfig(**parts)


def merge(data: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Apply ``section.key=value`` overrides (values parsed as YAML scalars)."""
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in data.items()}
    for item in overrides:
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not sep or not dot or not name:
            raise InputError("expected section.key=value", source="--set", value=item)
        out.setdefault(section, {})[name] = yaml_text.safe_load(value)
    return out


def with_overrides(config: RunConfig, **sections: Mapping[str, Any]) -> RunConfig:
    """A copy with some keys of some sections replaced, validated like the file."""
    changed = {}
    for name, values in sections.items():
        current = config.to_dict()[name]
        current.update(values)
        changed[name] = load_section(SECTIONS[name], current, f"override: {name}")
    return replace(config, **changed)
