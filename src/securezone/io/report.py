"""``report.html``: one self-contained page for people who will not open a GIS.

The page holds plotly's JavaScript inline (nothing is fetched from the network to view
it): a map of the secure zone (guaranteed inner approximation), the uncertainty band
and the possible set X on a time slider with the robots seen at each frame, the
secured-area curve (inner and outer approximations), and the run's parameters.

The map is drawn from the cell masks at a display resolution of at most ``max_px``
cells a side; a display cell is drawn secure only when every cell under it is
(block minimum), so the picture never shows more secure sea than was proven.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from . import atomic_path

__all__ = ["write_report", "display_state"]

#: Display values of a cell.
POSSIBLE, BAND, SECURE = 0.0, 1.0, 2.0


def display_state(inner: np.ndarray, outer: np.ndarray | None, sea: np.ndarray, step: int) -> np.ndarray:
    """``(ny', nx')`` display map: 2 secure, 1 band, 0 possible, NaN land; block minimum."""
    v = np.where(inner, SECURE, np.where(outer, BAND, POSSIBLE) if outer is not None else POSSIBLE)
    v = np.where(sea, v, np.inf)  # land does not lower a block with sea in it
    ny, nx = v.shape
    py, px = -ny % step, -nx % step
    v = np.pad(v, ((0, py), (0, px)), constant_values=np.inf)
    v = v.reshape(v.shape[0] // step, step, v.shape[1] // step, step).min(axis=(1, 3))
    v[np.isinf(v)] = np.nan
    return v


def write_report(path: str | Path, *, grid, world_raster, frames, positions_at, summary: dict,
                 params: dict, title: str, max_px: int = 250, max_frames: int = 60) -> None:
    """Write the report page atomically.

    Parameters
    ----------
    grid, world_raster
        The run's grid and world raster.
    frames
        :class:`securezone.io.gis.Frames` to show on the slider.
    positions_at
        ``k -> (n, 2)`` metric positions of the robots at sample ``k``.
    summary
        The run's summary (``times_s``, ``secure_area_km2``, ``secure_area_outer_km2``).
    params
        Parameters to list (name -> value).
    title
        Page title.
    max_px, max_frames
        Display resolution and the most slider frames (evenly spaced, the last kept).

    One function because it is the page's template: one section after the other.
    """
    import plotly.graph_objects as go
    import plotly.io as pio

    step = max(1, math.ceil(max(grid.ny, grid.nx) / max_px))
    sea = np.asarray(world_raster.outer, bool)
    xs = (grid.x0 + (np.arange(-(-grid.nx // step)) + 0.5) * step * grid.h) / 1e3
    ys = (grid.y0 + (np.arange(-(-grid.ny // step)) + 0.5) * step * grid.h) / 1e3
    colorscale = [[0.0, "#d62728"], [0.33, "#d62728"], [0.34, "#ffbf00"], [0.66, "#ffbf00"],
                  [0.67, "#2ca02c"], [1.0, "#2ca02c"]]
    ts = frames.times[frames.index]
    shown = np.unique(np.round(np.linspace(0, len(frames.index) - 1, min(max_frames, len(frames.index))))
                      .astype(int))
    plotly_frames = []
    for f in shown:
        k = frames.index[f]
        z = display_state(frames.inner[f], frames.outer[f], sea, step).astype(np.float32)
        p = np.asarray(positions_at(int(k)), float).reshape(-1, 2) / 1e3
        plotly_frames.append(go.Frame(
            name=f"{ts[f]:g}",
            data=[go.Heatmap(z=z, x=xs, y=ys, zmin=0, zmax=2, colorscale=colorscale, showscale=False,
                             hovertemplate="%{x:.2f} km, %{y:.2f} km<extra></extra>"),
                  go.Scatter(x=p[:, 0], y=p[:, 1], mode="markers", name="robots",
                             marker=dict(color="black", size=7, symbol="circle-open"))],
            layout=go.Layout(title_text=f"t = {ts[f]:g} s: green proven secure, amber uncertain, "
                                        "red possible intruder"),
        ))
    fig = go.Figure(data=plotly_frames[0].data, frames=plotly_frames)
    fig.update_layout(
        title=plotly_frames[0].layout.title,
        xaxis=dict(title="x (km)", scaleanchor="y", constrain="domain"),
        yaxis=dict(title="y (km)"),
        height=650, margin=dict(l=60, r=20, t=60, b=40), showlegend=False,
        sliders=[dict(
            active=0, currentvalue=dict(prefix="t (s) = "), pad=dict(t=40),
            steps=[dict(label=fr.name, method="animate",
                        args=[[fr.name], dict(mode="immediate", frame=dict(duration=0, redraw=True),
                                              transition=dict(duration=0))])
                   for fr in plotly_frames],
        )],
    )
    area = go.Figure()
    area.add_scatter(x=summary["times_s"], y=summary["secure_area_km2"], name="proven secure (inner)")
    area.add_scatter(x=summary["times_s"], y=summary["secure_area_outer_km2"], name="at most (outer)",
                     line=dict(dash="dot"))
    area.update_layout(title="secured area", xaxis_title="t (s)", yaxis_title="km²", height=380)
    map_div = pio.to_html(fig, include_plotlyjs=True, full_html=False, div_id="securezone-map",
                          auto_play=False)
    area_div = pio.to_html(area, include_plotlyjs=False, full_html=False, div_id="securezone-area")
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(json.dumps(v))}</td></tr>"
                   for k, v in params.items())
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;margin:1em 2em}} table{{border-collapse:collapse}}
th,td{{border:1px solid #ccc;padding:2px 8px;text-align:left}}</style></head>
<body><h1>{html.escape(title)}</h1>
<p>Green: proven free of undetected intruders (guaranteed inner approximation). Amber: the
uncertainty band (may be secure, not proven). Red: an undetected intruder may be there.
Coordinates: the run's metric frame (km).</p>
{map_div}
{area_div}
<h2>Parameters</h2><table>{rows}</table>
</body></html>
"""
    with atomic_path(path) as tmp:
        tmp.write_text(page, encoding="utf-8")
