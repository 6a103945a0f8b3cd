"""The ``securezone`` command line: one thin layer over the library.

Every command turns :class:`securezone.errors.InputError` into a one-line message
on stderr and exit status 2, and writes its outputs atomically.
"""

from __future__ import annotations

import os
import sys
import warnings

import typer

from . import __version__
from .errors import InputError, InputWarning

_default_showwarning = warnings.showwarning

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    help=(
        "Prove which part of a sea a fleet of robots has cleared of intruders, and steer "
        "the fleet to clear more (Vencatasamy, Jaulin & Zerr, 'Secure the zone')."
    ),
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"securezone {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """securezone: guaranteed secure zones for fleets of robots."""


# Commands live in securezone/commands/*.py and register themselves on `app`.
from .commands import register_all  # noqa: E402

register_all(app)


def _is_click_error(e: Exception) -> bool:
    classes = []
    try:
        import click

        classes.append(click.exceptions.ClickException)
    except ImportError:  # pragma: no cover
        pass
    try:
        from typer import _click  # typer >= 0.29 vendors click

        classes.append(_click.exceptions.ClickException)
    except (ImportError, AttributeError):
        pass
    return isinstance(e, tuple(classes))


def _one_line_warnings(message, category, filename, lineno, file=None, line=None):
    if issubclass(category, InputWarning):
        typer.echo(f"securezone: warning: {message}", err=True)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``securezone`` console script."""
    # numba's OpenMP threads sleep when idle instead of spinning: a run's two passes share
    # the cores (observer.pipeline.BackwardProcess), and a spinning thread between two
    # parallel kernels takes the other pass's core (read when the first kernel starts the
    # threads, so here, before any; a user's own setting wins)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    with warnings.catch_warnings():
        warnings.showwarning = _one_line_warnings
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        rc = app(args=argv, standalone_mode=False)
        if isinstance(rc, int):  # click returns typer.Exit codes instead of raising
            return rc
    except InputError as e:
        typer.echo(f"securezone: error: {e}", err=True)
        return 2
    except typer.Exit as e:
        return e.exit_code
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("securezone: interrupted", err=True)
        return 130
    except Exception as e:  # usage errors from click (typer may vendor its own copy)
        if _is_click_error(e):
            e.show()
            return 2
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
