"""The progress bar of long commands: drawn on a terminal, absent from logs."""

from __future__ import annotations

import io

from rich.console import Console

from tasched_ros.cli.progress import progress_bar


def test_a_terminal_gets_a_bar_that_reaches_the_total():
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=100)
    with progress_bar(3, "horizons", console) as step:
        for _ in range(3):
            step()
    text = out.getvalue()
    assert "horizons" in text and "3/3" in text


def test_a_log_gets_nothing():
    out = io.StringIO()
    with progress_bar(3, "horizons", Console(file=out, force_terminal=False)) as step:
        for _ in range(3):
            step()
    assert out.getvalue() == ""
