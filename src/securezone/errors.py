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


class InputWarning(UserWarning):
    """Input that securezone accepts but a user should know about (one line on stderr).

    Raised through :func:`warn_input`; the command line prints it as
    ``securezone: warning: ...``.
    """


def warn_input(message: str, path: str | None = None, line: int | None = None) -> None:
    """Warn about questionable input, naming the file and line like :class:`InputError`."""
    import warnings

    where = ""
    if path is not None:
        where = f"{path}:{line}: " if line is not None else f"{path}: "
    warnings.warn(f"{where}{message}", InputWarning, stacklevel=2)
