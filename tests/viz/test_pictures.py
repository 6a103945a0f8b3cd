"""Pictures a person reads: what is drawn, not only that a file exists.

Each picture is decoded and its pixels counted by colour: the secure zone (magenta), X
(blue), the policy colours of the audit; geographic runs carry lon/lat labels.
"""

from __future__ import annotations

import json

import matplotlib.colors as mcolors
import matplotlib.image as mimg
import numpy as np
import pytest

from oracles import escape_cases as ec
from securezone.commands.audit import audit_command
from securezone.commands.escape import escape_map
from securezone.commands.observe import observe_tracks
from securezone.viz.audit import COLOURS
from securezone.viz.maps import SECURE, X_BLUE, time_axis


def _share(png, colour: str, tol: float = 0.06) -> float:
    """Fraction of the picture's pixels within ``tol`` of ``colour`` (RGB, 0..1)."""
    img = mimg.imread(png)[..., :3]
    rgb = np.array(mcolors.to_rgb(colour))
    return float((np.abs(img - rgb).max(axis=-1) < tol).mean())


@pytest.fixture(scope="module")
def line_run(tmp_path_factory):
    return ec.observe_case(ec.line_case(), tmp_path_factory.mktemp("pictures") / "line")


def test_escape_map_shows_both_sets_and_witnesses(line_run):
    s = escape_map(line_run, samples=200, seed=3)
    png = line_run / "escape_map.png"
    assert _share(png, SECURE) > 0.01 and _share(png, X_BLUE) > 0.01
    assert _share(png, "#37d67a", 0.1) > 0  # the witness markers
    assert s["counts"]["witness"] > 0


def test_audit_png_shows_tracks_of_every_policy(line_run, tmp_path):
    s = audit_command(line_run, intruders=500, seed=2, progress=False, out=tmp_path)
    png = tmp_path / "audit.png"
    assert json.loads((tmp_path / "audit.json").read_text())["intruders"] == 500
    assert s["inside_secure_zone"] == 0
    assert _share(png, SECURE) > 0.002  # the line case's last secure zone is small
    for policy in ("flee", "greedy"):
        assert _share(png, COLOURS[policy], 0.05) > 1e-4, policy


def test_time_axis_units():
    assert time_axis(np.array([0.0, 100.0])) == (1.0, "t (s)")
    assert time_axis(np.array([0.0, 4 * 3600.0]))[1] == "t (h)"
    assert time_axis(np.array([0.0, 5 * 86400.0]))[1] == "t (days)"


def test_geographic_pictures_have_lon_lat_labels(tmp_path, monkeypatch):
    """A lon/lat run's escape map carries a graticule (degree labels), a metric one metres."""
    K = 30
    lon = np.linspace(0.01, 0.09, K)
    rows = ["t,robot,lon,lat"] + [f"{60.0 * k:.1f},a,{lon[k]:.6f},45.025" for k in range(K)]
    tracks = tmp_path / "tracks.csv"
    tracks.write_text("\n".join(rows) + "\n")
    out = tmp_path / "run"
    observe_tracks(tracks, range_m=600.0, intruder_speed=2.0, out=out, bbox="0,45,0.1,45.05",
                   cell=100.0, progress=False, png=False, gis=False)
    import securezone.viz.escape as vesc
    from securezone.proof.run import Run
    from securezone.viz.mission import draw_graticule

    seen = []

    def spy(ax, world, *a, **k):
        draw_graticule(ax, world, *a, **k)
        seen.append([t.get_text() for t in ax.get_xticklabels() + ax.get_yticklabels()])

    monkeypatch.setattr(vesc, "draw_graticule", spy)
    escape_map(out, samples=50, seed=1)
    assert Run.load(out).world.frame.geographic
    assert seen and any("°" in lab for lab in seen[0]), seen
