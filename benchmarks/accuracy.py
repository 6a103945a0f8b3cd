"""Accuracy of the guaranteed observer and of the paper's baseline against the oracle.

Runs every scenario of ``tests/observer/scenarios.py`` (the same cases as the oracle
tests) and prints, at the last step (or the worst step with ``--worst``):

- guaranteed violation %: area of the inner approximation outside the oracle's secure
  zone S, in % of area(S) (must stay under 0.1%);
- guaranteed band: area of S the inner approximation misses / perimeter(S) / h (cells);
- baseline violation % and band, the same for the paper's plain OpenCV recipe;
- outer band: area of the outer approximation beyond S / perimeter(S) / h (cells), and
  outer miss %: area of S outside the outer approximation (must stay under 0.1%).

Usage::

    python benchmarks/accuracy.py [--steps N] [--worst] [--only NAME]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from oracles import harness  # noqa: E402
from oracles import scenarios as sc  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=None, help="steps per scenario")
    ap.add_argument("--worst", action="store_true", help="worst checkpoint, not the last")
    ap.add_argument("--only", default=None, help="run only this scenario")
    args = ap.parse_args(argv)
    cases = [(n, c) for n, c in sc.default_cases() if args.only in (None, n)]
    head = (
        f"{'scenario':10} {'vbar*dt':>9} {'guar viol%':>10} {'guar band':>9} "
        f"{'base viol%':>10} {'base band':>9} {'outer band':>10} {'outer miss%':>11} {'s':>6}"
    )
    print("vbar*dt in cells; bands in cells (missed area / perimeter of oracle S / h)")
    print(head)
    print("-" * len(head))
    t_all = time.perf_counter()
    spent = {"oracle": 0.0, "observer": 0.0, "baseline": 0.0}
    for name, c in cases:
        kw = {} if args.steps is None else {"steps": args.steps}
        t0 = time.perf_counter()
        r = harness.simulate(sc.make(name, c, **kw))
        snaps = list(r.snapshots.values())
        for key, v in r.seconds.items():
            spent[key] += v
        if args.worst:
            g_v = max(s.inner.violation_pct for s in snaps)
            g_b = max(s.inner.band for s in snaps)
            b_v = max(s.baseline.violation_pct for s in snaps)
            b_b = max(s.baseline.band for s in snaps)
            o_b = max(s.outer.excess for s in snaps)
            o_m = max(100 * s.outer.missed / s.outer.oracle_area for s in snaps)
        else:
            s = r.last
            g_v, g_b = s.inner.violation_pct, s.inner.band
            b_v, b_b = s.baseline.violation_pct, s.baseline.band
            o_b, o_m = s.outer.excess, 100 * s.outer.missed / s.outer.oracle_area
        print(
            f"{name:10} {r.scenario.label():>9} {g_v:10.4f} {g_b:9.2f} "
            f"{b_v:10.3f} {b_b:9.2f} {o_b:10.2f} {o_m:11.4f} {time.perf_counter() - t0:6.1f}",
            flush=True,
        )
    each = ", ".join(f"{k} {v:.1f} s" for k, v in spent.items())
    print(f"total {time.perf_counter() - t_all:.1f} s (stepping: {each}; the rest is measuring)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
