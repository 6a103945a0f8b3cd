"""The audit's picture: the secure zone with sampled intruder tracks, and counts over time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["COLOURS", "save_audit_png"]

#: colours of the policies in audit.png
COLOURS = {"random": "#8c8c8c", "flee": "#9467bd", "coast": "#17becf", "witness": "#2ca02c",
           "greedy": "#ff7f0e"}


def save_audit_png(path: Path, res, prob, sets, *, shown: int = 80, seed: int = 0,
                   world=None) -> None:
    """Map of the secure zone with sampled intruder tracks, and the counts over time.

    With the run's ``world`` a geographic run gets a lon/lat graticule (else axes in m).
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from ..io import atomic_path
    from .maps import add_scale_bar, classify, draw_classes, time_axis
    from .mission import draw_graticule

    g = prob.grid
    K = len(prob.times)
    fig = plt.figure(figsize=(12, 6.2))
    ax = fig.add_axes([0.065, 0.08, 0.54, 0.84])
    layer = draw_classes(ax, prob.raster, classify(prob.raster, sets.secure(K - 1)))
    names = list(res.policies)
    rng = np.random.default_rng(seed)
    if res.history is not None:
        pick = []
        for i, _ in enumerate(names):
            m = np.flatnonzero(res.policy_of == i)
            if len(m):
                pick.extend(rng.choice(m, min(len(m), max(shown // len(names), 1)), replace=False))
        for v in pick:
            tr = res.history[:, v]
            ok = np.isfinite(tr[:, 0])
            c = COLOURS.get(names[res.policy_of[v]], "k")
            ax.plot(tr[ok, 0], tr[ok, 1], color=c, lw=0.7, alpha=0.85)
            last = tr[ok][-1]
            if res.detected_at[v] >= 0:
                ax.plot(*last, "x", color=c, ms=4)
            else:
                ax.plot(*last, "o", color=c, ms=2.5)
        for v in res.violators[:50]:
            tr = res.history[:, v]
            ok = np.isfinite(tr[:, 0])
            ax.plot(tr[ok, 0], tr[ok, 1], color="red", lw=1.2)
    rob = prob.positions[K - 1]
    if len(rob):
        ax.plot(rob[:, 0], rob[:, 1], "o", ms=3, mfc="#ffd400", mec="k", mew=0.3, ls="none")
    ax.set_xlim(g.x0, g.x0 + g.nx * g.h)
    ax.set_ylim(g.y0, g.y0 + g.ny * g.h)
    ax.set_aspect("equal")
    add_scale_bar(ax)
    draw_graticule(ax, world, fontsize=8)
    handles = [Line2D([], [], color=COLOURS.get(n, "k"), label=n) for n in names]
    handles.append(Line2D([], [], color="red", label=f"inside the secure zone ({res.inside_secure_zone})"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
    ax.set_title(f"audit: {res.intruders} intruders, {res.detected} detected, "
                 f"{res.undetected} undetected, {res.inside_secure_zone} inside the secure zone",
                 fontsize=9)
    ax2 = fig.add_axes([0.67, 0.56, 0.3, 0.36])
    scale, tlabel = time_axis(prob.times)
    ax2.plot(prob.times / scale, res.undetected_per_step, color="k")
    ax2.set_xlabel(tlabel, fontsize=8)
    ax2.set_ylabel("undetected intruders", fontsize=8)
    ax2.tick_params(labelsize=7)
    ax3 = fig.add_axes([0.67, 0.1, 0.3, 0.3])
    det = [res.policies[n]["detected"] for n in names]
    und = [res.policies[n]["undetected"] for n in names]
    xs = np.arange(len(names))
    ax3.bar(xs, det, color="#bbbbbb", label="detected")
    ax3.bar(xs, und, bottom=det, color=[COLOURS.get(n, "k") for n in names], label="undetected")
    ax3.set_ylabel("intruders", fontsize=8)
    ax3.set_xticks(xs, names, fontsize=7)
    ax3.tick_params(labelsize=7)
    ax3.legend(fontsize=7)
    wf = res.witness_fraction
    ax3.set_title(f"witness fraction {100 * wf['outside_band']:.1f}% outside the "
                  f"{wf['band_cells']}-cell band ({100 * wf['all']:.1f}% of X)", fontsize=8)
    layer.fit(100)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


