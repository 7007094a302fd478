"""The numpy IERS-A reader and the astropy-free time scales against astropy itself."""

from __future__ import annotations

import numpy as np
import pytest
from astropy.time import Time
from astropy.utils import iers

from tasched_ros.core.errors import InputError
from tasched_ros.core.sky import astro
from tasched_ros.core.sky.eop import earth_orientation

TIMES = np.concatenate([np.random.default_rng(3).uniform(1.0e8, 2.3e9, 500),
                        [1774008000.0, 1.0, 4.0e9]])  # inside, before and after the table


def test_table_equals_astropy_iers_a():
    ours, theirs = earth_orientation(), iers.IERS_A.open()
    np.testing.assert_array_equal(ours.mjd, theirs["MJD"].value)
    np.testing.assert_array_equal(ours.ut1_utc_s, theirs["UT1_UTC"].value)
    np.testing.assert_array_equal(ours.pm_x_arcsec, theirs["PM_x"].value)
    np.testing.assert_array_equal(ours.pm_y_arcsec, theirs["PM_y"].value)


def test_time_scales_equal_astropy_time():
    table = iers.IERS_A.open()
    t = Time(TIMES, format="unix", scale="utc")
    t.delta_ut1_utc = table.ut1_utc(t.jd1, t.jd2).to_value("s")
    with astro.known_leap_seconds():
        tt, ut1 = t.tt, t.ut1
    ours = astro.time_scales(TIMES)
    np.testing.assert_allclose(((ours.tt1 - tt.jd1) + (ours.tt2 - tt.jd2)) * 86400, 0, atol=1e-9)
    np.testing.assert_allclose(((ours.ut11 - ut1.jd1) + (ours.ut12 - ut1.jd2)) * 86400, 0,
                               atol=1e-9)
    pm_x, pm_y = table.pm_xy(t.jd1, t.jd2)
    np.testing.assert_allclose(ours.xp / astro.ARCSEC, pm_x.to_value("arcsec"), atol=1e-12)
    np.testing.assert_allclose(ours.yp / astro.ARCSEC, pm_y.to_value("arcsec"), atol=1e-12)


def test_not_a_finals_table_is_refused(tmp_path):
    bad = tmp_path / "finals.txt"
    bad.write_text("MJD UT1\n1 2\n")
    with pytest.raises(InputError, match="finals.txt.*fixed-width"):
        earth_orientation(str(bad))
