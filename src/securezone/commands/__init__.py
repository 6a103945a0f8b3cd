"""CLI commands, one module each; each module defines ``register(app)``."""

from __future__ import annotations

import importlib

import typer

#: Command modules, in the order they appear in ``--help``.
MODULES = [
    "run",
    "plan",
    "observe",
    "escape",
    "audit",
    "simulate",
    "world",
    "figures",
    "static",
    "scenarios",
    "sweep",
]


def register_all(app: typer.Typer) -> None:
    for name in MODULES:
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"{__name__}.{name}":
                continue  # not written yet
            raise
        mod.register(app)
