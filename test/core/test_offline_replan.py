"""Offline event-driven re-planning (``replan.enabled``): a site closed for hours loses no field.

ALMA's two telescopes fail early in a 3 h night shared with Cerro Tololo (their own MTBF/MTTR:
out for the rest of the night); the offline run re-plans when the rules of the ``replan`` section
say so, and Cerro Tololo observes fields the first plan had at ALMA. Their observability there is
checked with astropy directly, not with the core's visibility.
"""

from __future__ import annotations

import dataclasses
import sqlite3

import astropy.units as u
import numpy as np
from astropy.coordinates import AltAz, EarthLocation, SkyCoord, get_sun
from astropy.time import Time
from astropy.utils import iers
from pair_night import PAIR_SITES, write_pair_config

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.replan import replan_id
from tasched_ros.core.model import Outcome
from tasched_ros.core.sim.simulator import Simulator
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.world.faults import simulate_faults

iers.conf.auto_download = False


def night(tmp_path, replan: bool):
    """The pair night with ALMA's telescopes failing for good; its ledger path and outcome."""
    config = load_run_config(write_pair_config(tmp_path / "pair"),
                             [f"replan.enabled={'true' if replan else 'false'}"])
    alma, tololo = config.sites()
    broken = tuple(dataclasses.replace(t, mtbf_h=0.2, mttr_h=50.0) for t in alma.telescopes)
    sites = (dataclasses.replace(alma, telescopes=broken), tololo)
    path = tmp_path / f"ledger-{replan}.sqlite"
    with Ledger(path) as ledger:
        outcome = next(Simulator(config, ledger, sites=sites).run(1))
    return config, sites, path, outcome


def test_a_site_closed_for_hours_has_its_fields_observed_elsewhere(tmp_path):
    config, sites, off_path, off = night(tmp_path, replan=False)
    _, _, on_path, on = night(tmp_path, replan=True)
    horizon = config.horizon_at(0)
    faults = simulate_faults(sites, horizon, config.faults, config.simulation.seed)
    closed_from = max(f.start for f in faults if f.site == "alma")
    assert {f.site for f in faults} == {"alma"} and len(faults) == 2
    assert all(f.end == horizon.end for f in faults)  # out for the rest of the night

    first = off.planned.plan.plan_id
    with Ledger(on_path, read_only=True) as ledger:
        assert ledger.plan_ids() == [first, replan_id(first, 1)]
        replanned = ledger.plan(replan_id(first, 1))
    # closed_after_s of (forecast-open) closure, then the next block boundary
    decided = closed_from + config.replan.closed_after_s
    k = np.ceil((decided - horizon.start) / horizon.block_s)
    assert replanned.horizon.start == horizon.start + k * horizon.block_s
    assert "alma closed for 60 min" in replanned.stats.detail
    assert replanned.blocks and {b.site for b in replanned.blocks} == {"cerro_tololo"}
    with Ledger(off_path, read_only=True) as ledger:
        assert ledger.plan_ids() == [first]  # off: the first plan only, as before

    # what ALMA lost: its first-plan fields from the re-plan on
    lost = {b.field_id for b in off.planned.plan.blocks
            if b.site == "alma" and b.start >= replanned.horizon.start}
    done = Outcome.COMPLETED
    off_seen = {r.field_id for r in off.records if r.outcome == done}
    rescued = [r for r in on.records if r.field_id in lost - off_seen and r.outcome == done]
    assert rescued and {r.site for r in rescued} == {"cerro_tololo"}
    assert all(r.start >= replanned.horizon.start for r in rescued)

    # observable there, by astropy alone: field up, sun down over the whole exposure
    site = next(s for s in PAIR_SITES["sites"] if s["name"] == "cerro_tololo")
    where = EarthLocation.from_geodetic(site["lon_deg"] * u.deg, site["lat_deg"] * u.deg,
                                        site["height_m"] * u.m)
    radec = {f: (ra, dec) for f, ra, dec in sqlite3.connect(on_path).execute(
        "SELECT field_id, ra_deg, dec_deg FROM blocks")}
    for r in rescued:
        ra, dec = radec[r.field_id]
        when = Time([r.start, r.end], format="unix")
        frame = AltAz(obstime=when, location=where)
        alt = SkyCoord(ra * u.deg, dec * u.deg).transform_to(frame).alt.deg
        sun = get_sun(when).transform_to(frame).alt.deg
        assert (alt >= config.visibility.min_altitude_deg).all(), (r.field_id, alt)
        assert (sun <= config.visibility.twilight_deg).all(), (r.field_id, sun)
