"""Scenario keys set from the command line: ``--set key=value`` and sweep axes.

One rule for every place a user names a scenario key outside the file (``securezone run
--set``, ``securezone sweep --vary``): dotted keys (``robot.speed_max_mps``), checked
against the schema before anything runs (``strategy.*`` is checked by the strategy).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import InputError
from .scenario import Scenario, _validate

__all__ = ["check_key", "override", "scalar", "set_key"]


def scalar(token: str) -> Any:
    """A number, a boolean or a string (``40`` -> int, ``1.5`` -> float, ``true`` -> bool,
    ``10 min`` -> str, left to the scenario's own parsing)."""
    token = token.strip()
    for conv in (int, float):
        try:
            return conv(token)
        except ValueError:
            pass
    low = token.lower()
    if low in ("true", "false"):
        return low == "true"
    return token


def check_key(key: str, where: str) -> None:
    """Refuse a key that is not in the scenario schema (``strategy.*`` is the strategy's)."""
    parts = key.split(".")
    model: Any = Scenario
    for i, p in enumerate(parts):
        fields = getattr(model, "model_fields", None)
        if fields is None:
            raise InputError(f"{where}: unknown scenario key {key!r} ({'.'.join(parts[:i])} has no keys)")
        f = fields.get(p)
        if f is None or f.exclude:
            known = sorted(k for k, v in fields.items() if not v.exclude)
            prefix = ".".join(parts[:i])
            inside = f" in {prefix}" if prefix else ""
            raise InputError(f"{where}: unknown scenario key {key!r} (known{inside}: {', '.join(known)})")
        if p == "strategy" and i == 0:
            if len(parts) == 1:
                raise InputError(f"{where}: vary strategy parameters one by one (strategy.NAME)")
            return  # the strategy checks its own parameters (make_strategy)
        model = f.annotation


def set_key(data: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    d = data
    for p in parts[:-1]:
        nxt = d.get(p)
        d[p] = dict(nxt) if isinstance(nxt, Mapping) else {}
        d = d[p]
    d[parts[-1]] = value




def override(scenario: Scenario, assignments: Sequence[str], where: str = "--set") -> Scenario:
    """``scenario`` with ``key=value`` assignments applied and the result validated.

    Raises
    ------
    InputError
        Naming ``--set KEY``: a malformed assignment, an unknown key or a value the
        schema refuses.
    """
    import json

    if not assignments:
        return scenario
    data = json.loads(json.dumps(scenario.model_dump(mode="python"), default=str))
    for a in assignments:
        key, sep, value = a.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError(f"{where} {a!r}: expected KEY=VALUE, e.g. robots=80 or "
                             "robot.speed_max_mps=1.5")
        check_key(key, f"{where} {key}")
        set_key(data, key, scalar(value))
    try:
        return _validate(data, where, lambda loc: None, scenario.base_dir)
    except InputError as e:
        raise InputError(f"{where} {', '.join(assignments)}: {str(e).split(': ', 1)[-1]}") from None
