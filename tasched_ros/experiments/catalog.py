"""The paper's experiments (section 5, appendices A-C) as lists of run configurations.

Each experiment is a list of :class:`RunSpec` (``--set`` overrides of the shipped
``config/scheduler.yaml``) plus the key of its published table in ``paper_tables.yaml``.
``quick`` keeps the structure (every scenario's overrides) on small inputs and two horizons,
so the test suite runs the whole pipeline in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..core.errors import InputError
from .runner import RunSpec

TABLE2_SIZES = ((1, 50), (2, 50), (5, 100), (10, 200), (20, 500), (20, 1000))
QUICK_SIZE = ("n2", "50")
QUICK_DAYS = 2

# Appendix A's scenarios as visibility keys (see core/sky/visibility.py, "Moon semantics").
LUNAR = {
    "scen1": ("moon illumination < 5 %",
              ("visibility.moon_illumination_max=0.05", "visibility.moon_up=any")),
    "scen2": ("moon up, illumination 5-50 %",
              ("visibility.moon_illumination_min=0.05", "visibility.moon_illumination_max=0.5",
               "visibility.moon_up=up")),
    "scen3": ("moon up, illumination > 50 %",
              ("visibility.moon_illumination_min=0.5", "visibility.moon_up=up")),
}
HIGH_LATITUDE_SITES = ("inputs.sites=sites/table6_high_latitude.yaml",
                       "inputs.site_set=high_latitude_5x2")


@dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    paper_key: str
    runs: tuple[RunSpec, ...]
    note: str = ""

    @property
    def n_horizons(self) -> int:
        return sum(r.days for r in self.runs)


def size(sites: str, fields: str) -> tuple[str, ...]:
    return (f"inputs.site_set={sites}", f"inputs.fields={fields}")


def table2(quick: bool) -> Experiment:
    sizes = TABLE2_SIZES[:2] if quick else TABLE2_SIZES
    days = QUICK_DAYS if quick else 10
    return Experiment("table2", "Table 2: sites x fields, days 1-10", "table2", tuple(
        RunSpec(f"{s}x{f}", f"{s} sites x {f} fields", size(f"n{s}", str(f)), days)
        for s, f in sizes))


def ablation(name: str, title: str, scenarios: dict[str, tuple[str, tuple[str, ...]]],
             quick: bool, *, days: int = 10, base: tuple[str, ...] = size("n10", "200"),
             note: str = "") -> Experiment:
    """One run per scenario on the appendices' 10 sites x 200 fields (unless ``base`` says)."""
    if quick:
        base = tuple(o for o in base if not o.startswith("inputs.")) + size(*QUICK_SIZE)
        days = QUICK_DAYS
    return Experiment(name, title, name, tuple(
        RunSpec(key, label, (*base, *overrides), days)
        for key, (label, overrides) in scenarios.items()), note)


def table3(quick: bool) -> Experiment:
    return ablation("table3", "Table 3: altitude limits (10 sites x 200 fields, 10 days)", {
        f"alt{a}": (f"altitude > {a} deg", (f"visibility.min_altitude_deg={a}",))
        for a in (0, 30, 60)}, quick)


def table4(quick: bool) -> Experiment:
    return ablation("table4", "Table 4: lunar scenarios (10 sites x 200 fields, one month)",
                    LUNAR, quick, days=30,
                    note="one month = 30 consecutive 24 h horizons from horizon.start "
                         "(2026-03-20, a day after new moon)")


def table5(quick: bool) -> Experiment:
    sets = {"north": ("more sites in the north (north_heavy_10)",
                      ("inputs.site_set=north_heavy_10",)),
            "south": ("more sites in the south (south_heavy_10)",
                      ("inputs.site_set=south_heavy_10",))}
    if quick:  # the site sets are the scenario: keep them, shrink fields and days
        return Experiment("table5", "Table 5: site distribution", "table5", tuple(
            RunSpec(k, label, (*o, "inputs.fields=50"), QUICK_DAYS)
            for k, (label, o) in sets.items()))
    return ablation("table5", "Table 5: site distribution (10 sites x 200 fields, 10 days)",
                    sets, quick, base=("inputs.fields=200",))


def table6(quick: bool) -> Experiment:
    bands = {"low": "|dec| < 30 deg", "mid": "30 < |dec| < 60 deg", "high": "dec < -60 deg"}
    scenarios = {k: (f"1000 fields at {text}", (f"inputs.fields=fields/fields_{k}_1000.csv",))
                 for k, text in bands.items()}
    days = QUICK_DAYS if quick else 10
    return Experiment(
        "table6", "Table 6: field distribution (5 southern sites doubled, 1000 fields, 10 days)",
        "table6", tuple(RunSpec(k, label, (*HIGH_LATITUDE_SITES, *o), days)
                        for k, (label, o) in scenarios.items()),
        "sites: config/sites/table6_high_latitude.yaml (ALMA, MWA, Cerro Tololo, AAO, "
        "Paranal, each twice)")


def year(quick: bool) -> Experiment:
    weeks = QUICK_DAYS if quick else 52
    return Experiment(
        "year", "Figure 7: 5 sites x 100 fields over one year, one 24 h horizon a week",
        "year", (RunSpec("5x100", "5 sites x 100 fields, weekly", size("n5", "100"), weeks,
                         day_step=7),),
        "each week's horizon is planned with the survey history of the sampled horizons only")


BUILDERS = {"table2": table2, "table3": table3, "table4": table4, "table5": table5,
            "table6": table6, "year": year}


def experiment(name: str, quick: bool = False) -> Experiment:
    if name not in BUILDERS:
        raise InputError(f"unknown experiment; known: {', '.join(BUILDERS)}", source="NAME",
                         value=name)
    return BUILDERS[name](quick)
