"""Errors that name the bad input, so an operator can fix the file and lose nothing."""

from __future__ import annotations


class InputError(ValueError):
    """A config, field file or request value that cannot be used.

    The message names where the value came from (file and row, or request field) and the value.
    """

    def __init__(self, message: str, *, source: str = "", row: int | None = None,
                 value: object = None):
        self.source = source
        self.row = row
        self.value = value
        where = source + (f", row {row}" if row is not None else "")
        super().__init__(f"{where}: {message}" if where else message)
