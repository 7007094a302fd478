"""The report's figures, drawn with matplotlib's object API onto Agg canvases (no pyplot state).

Every figure has a fixed size in pixels (``figsize * DPI``, no tight bounding box) so that the
page can give each image its true size and a test can check it. Sky maps are Mollweide in
equatorial coordinates with right ascension increasing to the left, as on the sky.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.colors import BoundaryNorm
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ...core.model import Outcome
from ...core.survey.metrics import good_observations, per_field_totals
from .daily import DayRow
from .rundata import Day, RunData

DPI = 100
OUTCOME_COLOURS = {
    Outcome.COMPLETED: "#2e8b3e",
    Outcome.FAILED: "#e08a00",
    Outcome.ABORTED: "#c0282d",
    Outcome.SKIPPED: "#9a9a9a",
}
FOLLOW_UP_COLOUR = "#7b3fb5"
CLOSED_COLOUR = "#a9c4e4"
NO_TIME_COLOUR = "#f3ead2"
MISSED_COLOUR = "#6f6f6f"
POOR_COLOUR = "#a6d9a0"


@dataclass(frozen=True)
class FigureFile:
    """A written figure: its file name in the report folder and what the page says about it."""

    name: str
    title: str
    caption: str
    width_px: int
    height_px: int


def save(fig: Figure, folder: Path, name: str, title: str, caption: str) -> FigureFile:
    fig.savefig(folder / name, dpi=DPI)
    width, height = (int(round(v * DPI)) for v in fig.get_size_inches())
    return FigureFile(name, title, caption, width, height)


def new_figure(width_in: float, height_in: float) -> Figure:
    return Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")


def utc_day(t: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(t))


# -- metrics over the days ------------------------------------------------------------------


def metrics_by_day(rows: Sequence[DayRow], folder: Path) -> FigureFile:
    fig = new_figure(12.0, 6.6)
    axes = fig.subplots(2, 3)
    days = np.array([r.day for r in rows])
    m = [r.metrics for r in rows]
    panels = [
        ("UNO: std of visits per field", "visits", [x.uno for x in m], None),
        ("UCOT: std of observing time per field", "minutes", [x.ucot_min for x in m], None),
        ("UC: std of revisit intervals", "minutes", [x.uc_min for x in m], None),
        ("TAR: allocated / available telescope time", "percent", [100.0 * x.tar for x in m], None),
        (
            "Airmass of good observations",
            "airmass (median, bar = std)",
            [x.airmass_median for x in m],
            [x.airmass_std for x in m],
        ),
        (
            "5-sigma limiting magnitude",
            "m5 / mag (median, bar = std)",
            [x.m5_median for x in m],
            [x.m5_std for x in m],
        ),
    ]
    for ax, (title, unit, values, err) in zip(axes.flat, panels, strict=True):
        ax.errorbar(days, values, yerr=err, marker="o", capsize=4, color="#1f5f9f")
        ax.set_title(title, fontsize=11)
        ax.set_xlabel("day of the run (cumulative up to its end)")
        ax.set_ylabel(unit)
        ax.set_xticks(days)
        ax.grid(alpha=0.3)
    fig.suptitle("Survey metrics after each day", fontsize=13)
    return save(
        fig,
        folder,
        "metrics_by_day.png",
        "Metrics over the days",
        "The paper's metrics of the survey so far, after each day (Table 2's columns).",
    )


# -- sky maps ---------------------------------------------------------------------------------


def sky_x(ra_deg: np.ndarray) -> np.ndarray:
    """Mollweide longitude of right ascension: RA 180 deg in the middle, increasing leftwards."""
    return np.radians(180.0 - np.asarray(ra_deg, dtype=float))


def sky_axes(fig: Figure, title: str):
    ax = fig.add_subplot(projection="mollweide")
    ticks = np.arange(30, 360, 30)
    ax.set_xticks(sky_x(ticks))
    ax.set_xticklabels([f"{t // 15}h" for t in ticks], fontsize=9)
    ax.set_xlabel("right ascension (hours, increasing to the left)")
    ax.set_ylabel("declination (degrees)")
    ax.grid(alpha=0.4)
    ax.set_title(title, fontsize=12, pad=14)
    return ax


def marker_size(n_fields: int) -> float:
    return float(np.clip(6000.0 / max(n_fields, 1), 4.0, 60.0))


def sky_maps(run: RunData, folder: Path) -> list[FigureFile]:
    survey = run.table.select(run.table.field_id >= 0)  # a target's field (< 0) is no field
    counts, seconds = per_field_totals(good_observations(survey), run.fields.ids)
    x, y = sky_x(run.fields.ra_deg), np.radians(run.fields.dec_deg)
    size = marker_size(len(run.fields))
    never = counts == 0
    out = []
    for name, title, values, label, discrete in (
        (
            "sky_time.png",
            "Cumulative observing time per field",
            seconds / 60.0,
            "observing time (minutes)",
            False,
        ),
        (
            "sky_visits.png",
            "Number of visits per field",
            counts.astype(float),
            "good visits (completed, quality ok)",
            True,
        ),
    ):
        fig = new_figure(10.0, 5.8)
        ax = sky_axes(
            fig, f"{title} ({len(run.fields)} fields, {int(never.sum())} unobserved: grey rings)"
        )
        ax.scatter(
            x[never], y[never], s=size, facecolors="none", edgecolors="#b0b0b0", linewidths=0.6
        )
        top = max(int(counts.max()), 1)
        norm = BoundaryNorm(np.arange(0.5, top + 1.5), 256) if discrete else None
        dots = ax.scatter(
            x[~never],
            y[~never],
            c=values[~never],
            s=size,
            cmap="viridis",
            norm=norm,
            vmin=None if discrete else 0.0,
        )
        bar = fig.colorbar(dots, ax=ax, orientation="horizontal", shrink=0.6, pad=0.08)
        bar.set_label(label)
        if discrete:
            bar.set_ticks(np.arange(1, top + 1, max(1, top // 10)))
        out.append(
            save(
                fig,
                folder,
                name,
                title,
                f"{title} over the whole run (Mollweide, equatorial ICRS); fields never "
                "observed are the grey rings.",
            )
        )
    return out


LABEL_RISE_DEG = 3.0  # a label sits this far above its site, unless another is there
LABEL_STEP_DEG = 6.0  # about one 8 pt line on a 10 x 5.8 in map
LABEL_CHAR_DEG = 3.4  # about one 8 pt character


def label_spots(lon: np.ndarray, lat: np.ndarray, labels: list[str]) -> list[tuple[float, float]]:
    """Where each site's label goes (degrees): right of it, stepped down past earlier labels.

    Greedy from north to south, so clustered sites (Kitt Peak and its neighbours) get a
    readable column of labels joined to their markers by thin lines.
    """
    markers = [(x - 4.0, x + 4.0, y) for x, y in zip(lon, lat, strict=True)]
    placed: list[tuple[float, float, float]] = []  # (x0, x1, y) of labels already placed
    spots: list[tuple[float, float]] = [(0.0, 0.0)] * len(labels)
    for i in np.argsort(-lat, kind="stable"):
        x0 = lon[i] + 4.0
        x1 = x0 + LABEL_CHAR_DEG * len(labels[i])
        y = lat[i] + LABEL_RISE_DEG
        others = placed + markers[:i] + markers[i + 1 :]
        while any(a < x1 and x0 < b and abs(y - py) < LABEL_STEP_DEG for a, b, py in others):
            y -= LABEL_STEP_DEG
        placed.append((x0, x1, y))
        spots[i] = (float(x0), float(y))
    return spots


def sites_map(run: RunData, folder: Path) -> FigureFile:
    fig = new_figure(10.0, 5.8)
    ax = fig.add_subplot(projection="mollweide")
    lon = np.array([s.lon_deg for s in run.sites])
    lat = np.array([s.lat_deg for s in run.sites])
    done = good_observations(run.table)
    per_site = np.array([int(np.sum(done.site == s.name)) for s in run.sites])
    n_tel = np.array([s.n_telescopes for s in run.sites])
    dots = ax.scatter(
        np.radians(lon),
        np.radians(lat),
        s=60 + 40 * n_tel,
        c=per_site,
        cmap="plasma",
        edgecolors="black",
        linewidths=0.7,
        zorder=3,
    )
    labels = [f"{s.name} ({s.n_telescopes})" for s in run.sites]
    for text, (x, y), (lx, ly) in zip(
        labels, zip(lon, lat), label_spots(lon, lat, labels), strict=True
    ):
        moved = abs(ly - y - LABEL_RISE_DEG) > 1e-9
        ax.annotate(
            text,
            (np.radians(x), np.radians(y)),
            xytext=(np.radians(lx), np.radians(ly)),
            fontsize=8,
            zorder=4,
            va="center",
            arrowprops={"arrowstyle": "-", "lw": 0.5, "color": "#555555"} if moved else None,
        )
    ax.set_xticks(np.radians(np.arange(-150, 181, 30)))
    ax.set_xticklabels([])  # at the equator they collide with the sites; the grid says enough
    ax.set_xlabel("geographic longitude (meridians every 30 deg, 0 in the middle, east right)")
    ax.set_ylabel("geographic latitude (degrees)")
    ax.grid(alpha=0.4)
    ax.set_title(
        f"The {len(run.sites)} sites (telescopes in brackets; marker size = telescopes)",
        fontsize=12,
        pad=14,
    )
    bar = fig.colorbar(dots, ax=ax, orientation="horizontal", shrink=0.6, pad=0.08)
    bar.set_label("good observations over the run (completed, quality ok)")
    return save(
        fig,
        folder,
        "sites.png",
        "The sites",
        "Where the telescopes are (the paper's figure 4), coloured by what they observed.",
    )


# -- histograms -------------------------------------------------------------------------------


def histogram(
    values: np.ndarray, folder: Path, name: str, title: str, xlabel: str, step: float, colour: str
) -> FigureFile:
    finite = values[np.isfinite(values)]
    fig = new_figure(7.0, 4.4)
    ax = fig.add_subplot()
    if finite.size:
        lo, hi = np.floor(finite.min() / step) * step, np.ceil(finite.max() / step) * step
        bins = np.arange(lo, hi + step * 1.5, step)
        ax.hist(finite, bins=bins, color=colour, edgecolor="white")
        med = float(np.median(finite))
        ax.axvline(med, color="black", ls="--", lw=1.2, label=f"median {med:.2f}")
        ax.legend()
        stats = f"{finite.size} observations, median {med:.2f}, std {np.std(finite):.2f}"
    else:
        stats = "no good observation"
    ax.set_title(f"{title}\n{stats}", fontsize=11)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("good observations")
    ax.grid(alpha=0.3, axis="y")
    return save(
        fig,
        folder,
        name,
        title,
        f"{title} of every good observation of the run (completed, quality ok), as the "
        "metrics count them.",
    )


def histograms(run: RunData, folder: Path) -> list[FigureFile]:
    done = good_observations(run.table)
    return [
        histogram(done.airmass, folder, "airmass_hist.png", "Airmass", "airmass", 0.05, "#3b75af"),
        histogram(
            done.m5,
            folder,
            "m5_hist.png",
            "5-sigma limiting magnitude",
            "m5 (mag)",
            0.1,
            "#8c564b",
        ),
    ]


# -- the night's timeline -----------------------------------------------------------------


def _spans(mask: np.ndarray, start: float, step: float, t0: float) -> list[tuple[float, float]]:
    """(x, width) in hours since ``t0`` of the runs of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [
        ((start + a * step - t0) / 3600.0, (b - a) * step / 3600.0)
        for a, b in zip(edges[::2], edges[1::2], strict=True)
    ]


def _bars(table, sel: np.ndarray, t0: float) -> list[tuple[float, float]]:
    """(x, width) in hours of the selected observations; at least 30 s wide, to stay visible."""
    width = np.maximum(table.end[sel] - table.start[sel], 30.0)
    return list(zip((table.start[sel] - t0) / 3600.0, width / 3600.0, strict=True))


def timeline(run: RunData, day: Day, folder: Path) -> FigureFile:
    """One row per telescope plus one per site for the planned blocks nobody completed."""
    h = day.horizon
    rows = [(s, name) for s in run.sites for name in (*(t.name for t in s.telescopes), None)]
    fig = new_figure(14.0, 2.6 + 0.36 * len(rows))
    ax = fig.add_subplot()
    table = run.table
    today = (table.start >= h.start) & (table.start < h.end)
    site_at = {name: i for i, name in enumerate(day.visibility.site_names)}
    for y, (site, tel) in enumerate(rows):
        i = site_at[site.name]
        band = (y - 0.5, 1.0)
        if tel is None:  # the site's row: its planned blocks that no telescope completed
            missed = [
                ((b.start - h.start) / 3600.0, (b.end - b.start) / 3600.0)
                for b in run.missed
                if b.site == site.name and h.start <= b.start < h.end
            ]
            ax.broken_barh(missed, (y - 0.2, 0.4), facecolors=MISSED_COLOUR)
            ax.axhline(y + 0.5, color="#555555", lw=0.8)
            continue
        ax.broken_barh(
            _spans(~day.visibility.telescope_time[i], h.start, h.slot_s, h.start),
            band,
            facecolors=NO_TIME_COLOUR,
        )
        if day.dome_open is not None:
            ax.broken_barh(
                _spans(~day.dome_open[i], h.start, h.slot_s, h.start),
                band,
                facecolors=CLOSED_COLOUR,
            )
        down = [
            ((f.start - h.start) / 3600.0, (f.end - f.start) / 3600.0)
            for f in day.faults
            if f.site == site.name and f.telescope == tel
        ]
        ax.broken_barh(
            down,
            (y - 0.45, 0.9),
            facecolors="none",
            edgecolors="#c0282d",
            hatch="////",
            linewidths=0.8,
        )
        mine = today & (table.site == site.name) & (table.telescope == tel)
        for outcome in Outcome:
            sel = (
                mine
                & (table.outcome == outcome)
                & ~(run.follow_up & (outcome == Outcome.COMPLETED))
            )
            height = 0.3 if outcome == Outcome.SKIPPED else 0.6
            ax.broken_barh(
                _bars(table, sel, h.start),
                (y - height / 2, height),
                facecolors=OUTCOME_COLOURS[outcome],
            )
        completed = mine & (table.outcome == Outcome.COMPLETED)
        for sel, colour in (
            (completed & ~table.quality_ok, POOR_COLOUR),
            (completed & run.follow_up, FOLLOW_UP_COLOUR),
        ):
            ax.broken_barh(_bars(table, sel, h.start), (y - 0.3, 0.6), facecolors=colour)
    for p in run.plans:
        if h.start < p.horizon.start < h.end:
            x = (p.horizon.start - h.start) / 3600.0
            ax.axvline(x, color="black", ls="--", lw=1)
            ax.text(x, -0.55, " replan", fontsize=8, va="bottom")
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels(
        [f"{s.name} / {t}" if t else f"{s.name}: missed blocks" for s, t in rows], fontsize=9
    )
    ax.set_ylim(len(rows) - 0.5, -1.0)
    ax.set_xlim(0, h.duration_s / 3600.0)
    ax.set_xticks(np.arange(0, h.duration_s / 3600.0 + 0.1, 2))
    ax.set_xlabel(f"hours since the horizon start, {utc_day(h.start)}")
    ax.tick_params(axis="x", top=True, labeltop=True)  # tall figures: hours at both edges
    ax.grid(alpha=0.3, axis="x")
    handles = [Patch(color=OUTCOME_COLOURS[o], label=o.name.lower()) for o in Outcome]
    handles += [
        Patch(color=POOR_COLOUR, label="completed, poor quality"),
        Patch(color=FOLLOW_UP_COLOUR, label="follow-up (ToO)"),
        Patch(color=MISSED_COLOUR, label="planned block missed"),
        Patch(color=NO_TIME_COLOUR, label="no observing time (day, forecast closed)"),
        Patch(color=CLOSED_COLOUR, label="dome closed"),
        Patch(facecolor="none", edgecolor="#c0282d", hatch="////", label="fault"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=5, fontsize=9, frameon=False)
    ax.set_title(f"Day {day.index + 1}: what every telescope did", fontsize=12)
    return save(
        fig,
        folder,
        f"timeline_day{day.index + 1}.png",
        f"Timeline of day {day.index + 1}",
        "One row per telescope: observations by outcome (skipped tasks thin), dome "
        "closures, faults and replans; under each site, its planned blocks that no "
        "telescope completed.",
    )


def plan_timings(run: RunData, folder: Path) -> FigureFile:
    fig = new_figure(9.0, 4.0)
    ax = fig.add_subplot()
    x = np.arange(len(run.plans))
    bottom = np.zeros(len(run.plans))
    for key, colour in (
        ("visibility_s", "#6a9fd4"),
        ("build_s", "#f2b134"),
        ("solve_s", "#d1495b"),
    ):
        values = np.array([getattr(p.stats, key) for p in run.plans])
        ax.bar(x, values, bottom=bottom, color=colour, label=key.removesuffix("_s"))
        bottom += values
    ax.set_xticks(x)
    ax.set_xticklabels(
        [p.plan_id.removeprefix("plan-") for p in run.plans], rotation=30, ha="right", fontsize=8
    )
    ax.set_ylabel("wall time (seconds)")
    ax.set_title("Global plan: wall time per plan, by phase", fontsize=12)
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    return save(
        fig,
        folder,
        "plan_timings.png",
        "Planning time",
        "Wall seconds the global scheduler spent on each plan: visibility, model build and solve.",
    )
