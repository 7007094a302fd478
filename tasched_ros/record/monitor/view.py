"""The monitor's table with ``rich``: site rows bold, silent rows red, states coloured."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text

from .state import COLUMNS, MonitorState

STATE_STYLES = {
    "IDLE": "cyan",
    "SLEWING": "yellow",
    "EXPOSING": "green",
    "FAULT": "bold red",
    "OFFLINE": "magenta",
    "CLOSED": "blue",
    "SILENT": "bold red",
}


def state_text(value: str) -> Text:
    word = value.split(" ", 1)[0]
    return Text(value, style=STATE_STYLES.get(word, ""))


def table(state: MonitorState, now: float) -> Table:
    out = Table(
        title=state.headline(now),
        title_justify="left",
        expand=False,
        header_style="bold",
        pad_edge=False,
    )
    for name in COLUMNS:
        out.add_column(
            name, overflow="fold", no_wrap=name in ("site", "telescope", "results C/F/A/S")
        )
    for row in state.rows(now):
        style = "bold" if row.kind == "site" else ""
        if row.silent:
            style += " red"
        cells = [state_text(row.cells[c]) if c == "state" else Text(row.cells[c]) for c in COLUMNS]
        out.add_row(*cells, style=style.strip() or None, end_section=False)
    return out
