#!/usr/bin/env python3
"""Regenerate config/fields/*.csv from the ZTF field grids, byte for byte.

One master sequence is built and every set of n fields is its first n entries, so the sets are
nested (fields_50 is inside fields_100 ...) and share priorities:

1. the ZTF primary grid (ZTF_Fields.txt), in a seeded random order;
2. the other ZTF grids (ZTF_Fields_grids1-4.txt, ids not in the primary grid), seeded order;
3. extra positions for sets larger than the grids: a Fibonacci lattice on the sphere (uniform
   area density), ids 1000000 + k, in a seeded order.

Priorities are integers 1..3 drawn from a seeded RNG, one per position of the master sequence.
The appendix-C band sets (fields_low/mid/high_1000.csv) take the first 1000 entries of the same
kind of sequence restricted to Dec in [-30, 30], [-60, -30] or [30, 60], and [-90, -60]; the
lattice is then laid over the band alone so that it can fill it.

Usage: make_field_sets.py [--ztf-dir /work/shared/data/ztf] [--out config/fields]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

SEED = 20240321
SIZES = (50, 100, 200, 500, 1000, 5000, 10000)
EXTRA_ID = 1_000_000
BANDS = {"low": ((-30.0, 30.0),), "mid": ((-60.0, -30.0), (30.0, 60.0)), "high": ((-90.0, -60.0),)}


def read_ztf(path: Path) -> np.ndarray:
    """Read (id, ra, dec) rows of a ZTF grid file ('%'-commented header).

    The offset grids have a few RAs just below 0, wrapped here into [0, 360).
    """
    data = np.loadtxt(path, comments="%", usecols=(0, 1, 2))
    data[:, 1] %= 360.0
    return data[np.argsort(data[:, 0], kind="stable")]


def fibonacci(n: int, dec_lo: float, dec_hi: float) -> np.ndarray:
    """N lattice points uniform in area between two declinations, as (ra, dec) degrees."""
    k = np.arange(n) + 0.5
    z_lo, z_hi = np.sin(np.radians(dec_lo)), np.sin(np.radians(dec_hi))
    dec = np.degrees(np.arcsin(z_lo + (z_hi - z_lo) * k / n))
    ra = (np.degrees(k * np.pi * (3.0 - np.sqrt(5.0)))) % 360.0
    return np.stack([ra, dec], axis=1)


def master(ztf_dir: Path, n: int, bands: tuple[tuple[float, float], ...]) -> np.ndarray:
    """The first n (id, ra, dec, priority) of the master sequence restricted to ``bands``."""
    rng = np.random.default_rng(SEED)
    primary = read_ztf(ztf_dir / "ZTF_Fields.txt")
    others = read_ztf(ztf_dir / "ZTF_Fields_grids1-4.txt")
    others = others[~np.isin(others[:, 0], primary[:, 0])]
    grid = np.concatenate([primary[rng.permutation(len(primary))],
                           others[rng.permutation(len(others))]])
    grid = grid[in_bands(grid[:, 2], bands)]
    n_extra = max(0, n - len(grid))
    area = np.array([np.sin(np.radians(hi)) - np.sin(np.radians(lo)) for lo, hi in bands])
    counts = np.floor(n_extra * area / area.sum() + 0.5).astype(int)
    counts[-1] += n_extra - counts.sum()
    extra = np.concatenate([fibonacci(c, lo, hi)
                            for c, (lo, hi) in zip(counts, bands, strict=True)])
    extra = extra[rng.permutation(len(extra))]
    extra_ids = EXTRA_ID + np.arange(len(extra))
    rows = np.concatenate([grid, np.column_stack([extra_ids, extra])])[:n]
    priority = rng.integers(1, 4, size=len(rows))
    return np.column_stack([rows, priority])


def in_bands(dec: np.ndarray, bands: tuple[tuple[float, float], ...]) -> np.ndarray:
    return np.logical_or.reduce([(dec >= lo) & (dec <= hi) for lo, hi in bands])


def write_csv(path: Path, rows: np.ndarray) -> None:
    lines = ["id,ra_deg,dec_deg,priority"]
    for fid, ra, dec, pri in rows:
        ra_text = f"{ra:.5f}"
        if ra_text == "360.00000":
            ra_text = "0.00000"
        lines.append(f"{int(fid)},{ra_text},{dec:.5f},{int(pri)}")
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ztf-dir", type=Path, default=Path("/work/shared/data/ztf"))
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1]
                        / "config" / "fields")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    everything = master(args.ztf_dir, max(SIZES), ((-90.0, 90.0),))
    for n in SIZES:
        write_csv(args.out / f"fields_{n}.csv", everything[:n])
    for name, bands in BANDS.items():
        write_csv(args.out / f"fields_{name}_1000.csv", master(args.ztf_dir, 1000, bands))


if __name__ == "__main__":
    main()
