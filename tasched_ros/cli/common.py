"""What every command-line tool shares: config options, error reporting, run folders."""

from __future__ import annotations

import argparse
import sys
import textwrap
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from ..core.errors import InputError

if TYPE_CHECKING:
    from ..core.config import RunConfig

# The config and the summary are imported where they are used: they pull in astropy and scipy,
# seconds of a start that a tool only talking to the graph (``tasched-lifecycle --node``) spares.


def table_legend() -> str:
    """The metrics table's columns explained, for the ``--help`` of the tools that print it."""
    from ..core.survey.summary import LEGEND

    return "columns of the table (also in the run folder's summary.md):\n" + "\n".join(
        textwrap.fill(f"{name}: {text}", 79, initial_indent="  ", subsequent_indent="    ")
        for name, text in LEGEND.items())


def config_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, default=None,
                        help="run configuration YAML (default: the shipped config/scheduler.yaml)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="SECTION.KEY=VALUE", help="override one config key (repeatable)")


def run_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of a simulated run that stand for config keys (see :func:`run_overrides`)."""
    parser.add_argument("--days", type=int, default=None, help="horizons (simulation.days)")
    parser.add_argument("--seed", type=int, default=None, help="seed (simulation.seed)")
    parser.add_argument("--weather", action="store_true", help="random clouds and seeing")


def run_overrides(args: argparse.Namespace) -> list[str]:
    """``--days``/``--seed``/``--weather`` as the ``section.key=value`` overrides they mean."""
    extra = [f"simulation.days={args.days}"] if args.days is not None else []
    extra += [f"simulation.seed={args.seed}"] if args.seed is not None else []
    extra += ["simulation.weather=true"] if args.weather else []
    return extra


def load_config(args: argparse.Namespace, extra: Sequence[str] = ()) -> RunConfig:
    from ..core.config import load_run_config

    return load_run_config(args.config, [*args.overrides, *extra])


def run_folder(base: Path | None, prefix: str = "runs") -> Path:
    """A fresh ``runs/<UTC stamp>/`` (or the folder asked for)."""
    folder = base or Path(prefix) / time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def guarded(main: Callable[[list[str] | None], int]) -> Callable[[list[str] | None], int]:
    """Turn bad input into one clear line on stderr and exit status 2, not a traceback."""
    def wrapper(argv: list[str] | None = None) -> int:
        try:
            return main(argv)
        except InputError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
    wrapper.__doc__ = main.__doc__
    return wrapper


def print_table(rows: Sequence[dict[str, str]], out: TextIO | None = None) -> None:
    """A markdown table: the paper's tables read the same way."""
    from ..core.survey.summary import markdown_table

    (out or sys.stdout).write(markdown_table(rows))
