"""Barrier (paper section 4.3) against geodesic fronts, on the bay and on the archipelago.

Runs whole missions (fleet, observer, smoother; no pictures) and prints the comparison
table of ``docs/strategies.md``: time to 80 % and 95 % proven secure, robot-hours to
95 %, sweep efficiency (the fleet's sweep limit area / (2 n d V) over the time to 95 %),
robots more than one cell outside the sea, and the run's wall time.

Heavy: every mission is a full one (the Bay of Biscay at 500 m cells takes several
minutes on 2 cores); ``--only NAME`` runs one row. Not part of the test suite.

Usage::

    python benchmarks/strategies.py [--only biscay|biscay-fronts|seto|seto-barrier]
"""

from __future__ import annotations

import argparse
import time

from securezone.errors import InputError
from securezone.mission.runner import run_mission
from securezone.mission.scenario import resolve_scenario

#: (row, scenario, overrides)
ROWS = [
    ("biscay", "biscay", {}),
    ("biscay-fronts", "biscay-fronts", {}),
    # the barrier on the archipelago: a straight start line across the western end
    # (Kanmon - Cape Sada), sweeping east; its chain crosses the islands
    ("seto-barrier", "seto", {"strategy": {"name": "barrier", "start": [[130.99, 33.95], [132.0, 33.33]],
                                           "reference_speed": 1.7}}),
    ("seto", "seto", {}),
]


def _fmt(x, scale=1.0, nd=2):
    return "–" if x is None else f"{x / scale:.{nd}f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=None)
    a = ap.parse_args(argv)
    print("| mission | strategy | robots | secured at end | time to 80 % (d) | time to 95 % (d) | "
          "robot-hours to 95 % | sweep limit (d) | efficiency | robots > 1 cell off sea | run time (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for row, name, over in ROWS:
        if a.only and a.only != row:
            continue
        sc = resolve_scenario(name)
        if over:
            sc = sc.model_copy(update={"strategy": type(sc.strategy)(**over["strategy"])})
        t0 = time.perf_counter()
        try:
            res = run_mission(sc, "/tmp/securezone-bench-strategies", progress=False, outputs=False)
        except InputError as e:
            print(f"| {row} | {sc.strategy.name} | {sc.robots} | refused: {e} | | | | | | | |")
            continue
        wall = time.perf_counter() - t0
        s = res.summary
        print(f"| {row} | {sc.strategy.name} | {s['robots']} | {100 * s['secured_fraction_final']:.1f} % | "
              f"{_fmt(s['time_to_80_percent_s'], 86400)} | {_fmt(s['time_to_95_percent_s'], 86400)} | "
              f"{_fmt(s['robot_hours_to_95_percent'], 1, 0)} | {_fmt(s['sweep_limit_s'], 86400)} | "
              f"{s['sweep_efficiency']:.2f} | {100 * s['robots_on_land_fraction']:.1f} % | {wall:.0f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
