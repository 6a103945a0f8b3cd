"""The picture of a fleet sizing study (``securezone sweep``): ``sweep.png``.

Left: the fraction of the sea proven secure (the causal, guaranteed inner zone of
equation (2)) at the end of each mission against the first varied key, one line per
value of the others. Right: the time to the target fraction (95% without one), with the
planner's deadline and the smallest fleet that meets it marked on each line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..io import atomic_path
from ..units import target_column

__all__ = ["save_sweep_plot"]


def _label(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def save_sweep_plot(path: str | Path, study, rows: Sequence[Mapping[str, Any]],
                    answer: Sequence[Mapping[str, Any]] | None = None) -> None:
    """Draw the study's two panels into ``path`` (PNG, written atomically).

    Parameters
    ----------
    path
        The PNG file.
    study
        The :class:`securezone.mission.sweep.Study` (its axes, target and deadline).
    rows
        The sweep's rows (:attr:`securezone.mission.sweep.SweepResult.rows`).
    answer
        :func:`securezone.mission.sweep.smallest_meeting`, marked with stars.

    One function: the two panels of one figure.
    """
    first = study.axes[0]
    xkey = ",".join(first.keys)
    others = [k for a in study.axes[1:] for k in a.keys]
    xs_all = [tuple(r[k] for k in first.keys) for r in rows]
    numeric = len(first.keys) == 1 and all(isinstance(x[0], int | float) and not isinstance(x[0], bool)
                                           for x in xs_all)
    order = sorted(set(xs_all), key=lambda x: x[0] if numeric else str(x))
    pos = {x: (x[0] if numeric else i) for i, x in enumerate(order)}
    target = study.target if study.target is not None else 0.95
    tcol = target_column(target)
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in others), []).append(r)

    fig = Figure(figsize=(11, 4.2))
    ax1, ax2 = fig.subplots(1, 2)
    colors = [f"C{i % 10}" for i in range(len(groups))]
    failed_any = False
    lows = ax1.get_xaxis_transform()  # x in data, y in axes coordinates: failures along the bottom
    for gi, ((g, rs), col) in enumerate(zip(groups.items(), colors, strict=True)):
        lab = ", ".join(f"{k} = {_label(v)}" for k, v in zip(others, g, strict=True)) or "all cases"
        pts: dict[tuple, list] = {}
        for r in rs:
            pts.setdefault(tuple(r[k] for k in first.keys), []).append(r)
        xs = sorted(pts, key=lambda x: pos[x])
        frac, tt, bad = [], [], []
        for x in xs:
            ok = [r for r in pts[x] if not r.get("error")]
            if not ok:
                bad.append(pos[x])
            f = [r["secured_fraction_final"] for r in ok]
            t = [r.get(tcol, math.nan) for r in ok]
            frac.append(100 * float(np.mean(f)) if ok else math.nan)
            tt.append(float(np.mean(t)) / 86400 if ok and not any(math.isnan(v) for v in t) else math.nan)
        xp = [pos[x] for x in xs]
        ax1.plot(xp, frac, "o-", color=col, ms=4, lw=1.4, label=lab)
        ax2.plot(xp, tt, "o-", color=col, ms=4, lw=1.4, label=lab)
        if bad:
            failed_any = True
            ax1.plot(bad, [0.03 + 0.035 * gi] * len(bad), "x", color=col, ms=6, mew=1.5, transform=lows,
                     clip_on=False)
        if answer:
            for a in answer:
                if tuple(a["group"].get(k) for k in others) == g and a["smallest"] is not None:
                    x = a["smallest"] if isinstance(a["smallest"], tuple) else (a["smallest"],)
                    if len(first.keys) > 1:
                        x = tuple(a["smallest"][k] for k in first.keys)
                    if x in pos:
                        ax2.plot([pos[x]], [a["time_s"] / 86400], "*", color=col, ms=15, mec="k", mew=0.6,
                                 zorder=5)
    ax1.axhline(100 * target, color="k", lw=0.6, ls=":", label=f"target {100 * target:g}%")
    lo, hi = ax1.get_ylim()
    ax1.set_ylim(lo - 0.3 * (hi - lo) if failed_any else lo, min(100.5, hi))  # room for the x marks
    ax1.set_ylabel("% of O proven secure at the end")
    ax2.set_ylabel(f"time to {100 * target:g}% proven secure (days)")
    if study.within_s is not None:
        ax2.axhline(study.within_s / 86400, color="crimson", lw=1.0, ls="--",
                    label=f"deadline {study.within_s / 86400:g} d (star: smallest {xkey} that meets it)")
    for ax in (ax1, ax2):
        ax.set_xlabel(xkey)
        ax.grid(True, lw=0.3)
        if not numeric:
            ax.set_xticks(range(len(order)), [", ".join(_label(v) for v in x) for x in order])
    ax1.legend(fontsize=7, loc="best")
    ax2.legend(fontsize=7, loc="best")
    note = "x along the bottom: the case failed (see the error column of sweep.csv)" if failed_any else ""
    title = f"{study.base.name}: {len(rows)} missions"
    if study.target is not None and study.within_s is not None:
        title += f"; question: {100 * study.target:g}% within {study.within_s / 86400:g} d"
    fig.suptitle(title, fontsize=10)
    if note:
        fig.text(0.01, 0.01, note, fontsize=7, color="0.3")
    fig.tight_layout(rect=(0, 0.03, 1, 0.95))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
