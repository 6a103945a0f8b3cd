"""Test set-up shared by every package's tests.

The independent judges live in the ``oracles`` package (``tests/oracles``), importable
from any test as ``from oracles import observer as orc`` because ``pyproject.toml`` puts
``tests`` on pytest's ``pythonpath``: no test edits ``sys.path``. The tests mirror the
library's packages (``tests/world``, ``tests/fleet``, ``tests/observer``, ...).
"""
