"""A run folder never mixes two runs' files."""

from __future__ import annotations

from securezone.io import clear_run_outputs


def test_clear_run_outputs_removes_only_run_files(tmp_path):
    owned = ["run.json", "run.npz", "summary.json", "secure_zone.geojson", "secure_zone_t500.geojson",
             "escape.geojson", "audit.png", "map.png", "tracks.csv"]
    mine = ["notes.txt", "secure_zone.geojson.bak", "data.csv"]
    for name in owned + mine:
        (tmp_path / name).write_text("x")
    (tmp_path / "cases").mkdir()
    gone = {p.name for p in clear_run_outputs(tmp_path)}
    assert gone == set(owned)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(mine + ["cases"])
    assert clear_run_outputs(tmp_path / "missing") == []
