"""Earth orientation (UT1-UTC, polar motion) from the bundled IERS-A table, read with numpy.

astropy's CDS reader takes about a second per process for this file, and every node process
needs it (drivers judge visits, sites and the planner compute altitudes): a night of 23
processes spent tens of CPU seconds just parsing it. The table is fixed-width, so slicing the
columns as bytes gives the same values in milliseconds. Values follow astropy's ``IERS_A``:
Bulletin-B columns where present, else Bulletin A; rows without a UT1-UTC or polar-motion
prediction are dropped; times outside the table take its first or last values; linear
interpolation in MJD with the leap-second jump removed from UT1-UTC. (astropy's default
``IERS_Auto`` also swaps in the IERS-B series for past dates: up to 5 ms of UT1 before 2026,
nothing that a 5-minute slot grid resolves.)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from astropy_iers_data import IERS_A_FILE

from ..errors import InputError

MJD_ZERO = 2400000.5
#: 0-based [start, stop) byte columns of ``finals2000A`` (ReadMe.finals2000A, 1-based).
COLUMNS = {
    "mjd": (7, 15),
    "pm_flag_a": (16, 17),
    "pm_x_a": (18, 27),
    "pm_y_a": (37, 46),
    "ut1_utc_a": (58, 68),
    "pm_x_b": (134, 144),
    "pm_y_b": (144, 154),
    "ut1_utc_b": (154, 165),
}


@dataclass(frozen=True)
class EarthOrientation:
    """Daily UT1-UTC (s) and polar motion (arcsec) at UTC MJDs, ascending."""

    mjd: np.ndarray
    ut1_utc_s: np.ndarray
    pm_x_arcsec: np.ndarray
    pm_y_arcsec: np.ndarray

    def at(self, utc1: np.ndarray, utc2: np.ndarray) -> tuple[np.ndarray, ...]:
        """UT1-UTC, x_p, y_p at two-part UTC Julian dates (interpolated, clipped to the table)."""
        mjd = np.floor(utc1 - MJD_ZERO + utc2)
        day_fraction = utc1 - (MJD_ZERO + mjd) + utc2
        i = np.searchsorted(self.mjd, mjd, side="right")
        i1 = np.clip(i, 1, len(self.mjd) - 1)
        i0 = i1 - 1
        frac = (mjd - self.mjd[i0] + day_fraction) / (self.mjd[i1] - self.mjd[i0])
        out = []
        for column, leap in ((self.ut1_utc_s, True), (self.pm_x_arcsec, False),
                             (self.pm_y_arcsec, False)):
            step = column[i1] - column[i0]
            if leap:  # a leap second is a 1 s jump of UT1-UTC between two rows
                step = step - np.round(step)
            value = column[i0] + frac * step
            value = np.where(i == 0, column[0], value)
            out.append(np.where(i == len(column), column[-1], value))
        return tuple(out)


def _floats(rows: np.ndarray, name: str) -> np.ndarray:
    start, stop = COLUMNS[name]
    cells = rows[:, start:stop].copy().view(f"S{stop - start}").ravel()
    blank = np.char.strip(cells) == b""
    cells[blank] = b"nan"
    return cells.astype(np.float64)


@cache
def earth_orientation(path: str = IERS_A_FILE) -> EarthOrientation:
    """The table of ``path`` (default: astropy-iers-data's bundled finals2000A.all)."""
    raw = np.fromfile(path, dtype=np.uint8)
    width = int(np.argmax(raw == ord("\n"))) + 1
    if width < COLUMNS["ut1_utc_b"][1] or raw.size % width:
        raise InputError(f"{path}: not a fixed-width finals2000A table (line width {width})")
    rows = raw.reshape(-1, width)
    ut1_a, ut1_b = _floats(rows, "ut1_utc_a"), _floats(rows, "ut1_utc_b")
    pm_a = _floats(rows, "pm_x_a"), _floats(rows, "pm_y_a")
    pm_b = _floats(rows, "pm_x_b"), _floats(rows, "pm_y_b")
    keep = np.isfinite(ut1_a) & (rows[:, COLUMNS["pm_flag_a"][0]] != ord(" "))
    b_pm = np.isfinite(pm_b[0]) & np.isfinite(pm_b[1])
    return EarthOrientation(
        _floats(rows, "mjd")[keep],
        np.where(np.isnan(ut1_b), ut1_a, ut1_b)[keep],
        np.where(b_pm, pm_b[0], pm_a[0])[keep],
        np.where(b_pm, pm_b[1], pm_a[1])[keep],
    )
