"""Errors that the command line turns into one-line messages (exit status 2)."""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: the message names the file, the line and the fix.

    Parameters
    ----------
    message
        What is wrong and how to fix it.
    path
        The file at fault, if any.
    line
        The 1-based line number in ``path``, if known.
    """

    def __init__(self, message: str, path: str | None = None, line: int | None = None):
        self.path = path
        self.line = line
        where = ""
        if path is not None:
            where = f"{path}:{line}: " if line is not None else f"{path}: "
        super().__init__(f"{where}{message}")
