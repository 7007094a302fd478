"""Progress of long commands, drawn with ``rich`` on a terminal and left out of logs and pipes.

A CI log or a redirected run gets no bar at all (no carriage returns, no ANSI codes), only what
the command prints anyway.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)


@contextmanager
def progress_bar(total: int, what: str,
                 console: Console | None = None) -> Iterator[Callable[[], None]]:
    """Yield ``step()``, which advances a bar of ``total`` steps (on stderr by default)."""
    console = console or Console(stderr=True)
    if not console.is_terminal:
        yield lambda: None
        return
    columns = (TextColumn(what), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TimeRemainingColumn())
    with Progress(*columns, console=console) as bar:
        task = bar.add_task(what, total=total)
        yield lambda: bar.advance(task)
