"""Progress of long commands, drawn with ``rich`` on a terminal and left out of logs and pipes.

A CI log or a redirected run gets no bar at all (no carriage returns, no ANSI codes), only what
the command prints anyway.
"""

from __future__ import annotations

import math
import time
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


@contextmanager
def live_status(console: Console | None = None, *, quiet: bool = False,
                every_s: float = 5.0) -> Iterator[Callable[[str], None]]:
    """Yield ``show(text)`` for a changing one-line status (a night's sim time and results).

    On a terminal it is one live line (rich); in a log, the text as a plain line at most once
    every ``every_s`` wall seconds; with ``quiet``, nothing.
    """
    console = console or Console()
    if quiet:
        yield lambda text: None
        return
    if console.is_terminal:
        with console.status("", spinner="dots") as status:
            yield lambda text: status.update(text)
        return
    last = [-math.inf]

    def show(text: str) -> None:
        now = time.monotonic()
        if now - last[0] >= every_s:
            last[0] = now
            console.print(text, highlight=False, soft_wrap=True)

    yield show
