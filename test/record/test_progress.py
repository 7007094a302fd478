"""The progress bar of long commands: drawn on a terminal, absent from logs."""

from __future__ import annotations

import io

from rich.console import Console

from tasched_ros.cli.progress import live_status, progress_bar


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


def test_a_status_line_is_live_on_a_terminal_and_sparse_in_a_log():
    out = io.StringIO()
    with live_status(Console(file=out, force_terminal=False), every_s=3600.0) as show:
        for k in range(5):
            show(f"results {k}")
    assert out.getvalue() == "results 0\n"  # once per every_s, plain text
    quiet = io.StringIO()
    with live_status(Console(file=quiet, force_terminal=True), quiet=True) as show:
        show("results 1")
    assert quiet.getvalue() == ""
    live = io.StringIO()
    with live_status(Console(file=live, force_terminal=True, width=80)) as show:
        show("results 7")
    assert "results 7" in live.getvalue()
