"""Compressed possible sets (issue 13): sizes and times on a stored run.

Reads the possible sets of a run folder (``securezone run --out DIR``; either format of
``run.npz``), and for each pass prints: the packed size (``K ny ceil(nx/8)``, what the
passes held before issue 13), the compressed size at zlib levels 1 (what
:class:`securezone.observer.planes.PackedPlanes` used for the whole plane until its
tiles were classified), 6 and 9, and the tiled planes themselves (``tiled``: empty and
full tiles one byte of class, zlib level 1 over the rest), the per-sample ratio
(quantiles), and the time to store and read one plane.

Run: ``python benchmarks/planes.py DIR [--levels 1 6 9]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import zlib
from pathlib import Path

import numpy as np

from securezone.observer.planes import PackedPlanes
from securezone.proof.run import Run


def _row(name, how, raw, comp, tc, td) -> None:
    ratios = [len(r) / len(c) for r, c in zip(raw, comp, strict=True)]
    nraw, ncomp = sum(map(len, raw)), sum(map(len, comp))
    print(f"| {name} | {how} | {nraw / 1e6:.1f} | {ncomp / 1e6:.2f} | {nraw / ncomp:.0f} | "
          f"{min(ratios):.0f} / {statistics.median(ratios):.0f} / {max(ratios):.0f} | "
          f"{1e3 * tc:.2f} | {1e3 * td:.2f} |", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--levels", type=int, nargs="+", default=[1, 6, 9])
    a = ap.parse_args(argv)
    run = Run.load(a.run)
    g = run.grid
    print(f"{a.run}: grid {g.ny} x {g.nx} (h = {g.h:g} m), {len(run.times)} samples, "
          f"format {run.meta['format']}")
    print("| pass | level | packed (MB) | compressed (MB) | ratio | per-sample ratio (min / median / max) "
          "| store (ms a plane) | read (ms a plane) |\n|---|---|---|---|---|---|---|---|")
    for name in ("possible", "possible_backward"):
        planes = getattr(run, name)
        if planes is None:
            continue
        raw = [np.ascontiguousarray(planes[k]).tobytes() for k in range(len(planes))]
        for level in a.levels:
            t0 = time.perf_counter()
            comp = [zlib.compress(r, level) for r in raw]
            tc = (time.perf_counter() - t0) / len(raw)
            t0 = time.perf_counter()
            for c in comp:
                zlib.decompress(c)
            td = (time.perf_counter() - t0) / len(raw)
            _row(name, str(level), raw, comp, tc, td)
        tiled = PackedPlanes(len(raw), g.ny, g.nx)
        packed = [np.frombuffer(r, np.uint8).reshape(g.ny, -1) for r in raw]
        t0 = time.perf_counter()
        for k, p in enumerate(packed):
            tiled[k] = p
        tc = (time.perf_counter() - t0) / len(raw)
        t0 = time.perf_counter()
        for k in range(len(raw)):
            tiled[k]
        td = (time.perf_counter() - t0) / len(raw)
        _row(name, "tiled", raw, [bytes(c) for c in tiled._chunks], tc, td)
    return 0


if __name__ == "__main__":
    sys.exit(main())
