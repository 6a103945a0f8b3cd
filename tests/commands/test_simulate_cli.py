"""``securezone simulate``: files, CSV layout, robot numbering and input errors."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from PIL import Image

from securezone.cli import main


def _read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize(
    "scenario, args, robots, samples",
    [
        ("ellipse", ["--robots", "5", "--duration", "2", "--dt", "0.1"], 5, 21),
        ("circle", ["--robots", "8", "--duration", "25", "--dt", "0.5"], 8, 51),
        ("flocking", ["--robots", "6", "--duration", "2", "--dt", "0.1"], 6, 21),
        ("convoy", ["--robots", "3", "--duration", "45", "--dt", "0.5"], 4, 91),  # leader + 3
    ],
)
def test_simulate_writes_csv_snapshots_and_animation(tmp_path, scenario, args, robots, samples):
    out = tmp_path / scenario
    rc = main(["simulate", scenario, "--out", str(out), "--seed", "3", *args])
    assert rc == 0
    header, table = _read(out / "trajectories.csv")
    assert header == ["t", "robot", "x", "y", "heading", "speed"]
    t, robot = table[:, 0], table[:, 1].astype(int)
    assert table.shape == (samples * robots, 6)
    np.testing.assert_array_equal(np.unique(robot), np.arange(robots))
    dt = float(args[args.index("--dt") + 1])
    np.testing.assert_allclose(np.unique(t), dt * np.arange(samples), atol=1e-9)
    assert np.all(np.diff(t) >= 0)  # by time, then robot
    np.testing.assert_array_equal(robot[:robots], np.arange(robots))
    assert np.all(np.abs(table[:, 4]) <= np.pi + 1e-9)
    if scenario == "flocking":
        np.testing.assert_allclose(table[:, 5], 1.0)
    if scenario == "circle":
        # numbering: robot i tracks c_i(t) = (cos(at + 2iπ/m), sin(at + 2iπ/m)), section 2.2
        last = table[t == t.max()]
        phi = 0.1 * last[0, 0] + 2 * np.pi * last[:, 1] / robots
        np.testing.assert_allclose(last[:, 2], np.cos(phi), atol=1e-3)
        np.testing.assert_allclose(last[:, 3], np.sin(phi), atol=1e-3)
    if scenario == "convoy":
        # robot 0 is the leader, on (20 sin 0.1t, 5 cos 0.1t) (section 2.3); robot i is the
        # i-th follower, so the distance to the leader grows with i
        last = table[t == t.max()]
        tt = last[0, 0]
        assert np.hypot(last[0, 2] - 20 * np.sin(0.1 * tt), last[0, 3] - 5 * np.cos(0.1 * tt)) < 0.5
        back = np.hypot(last[1:, 2] - last[0, 2], last[1:, 3] - last[0, 3])
        assert np.all(np.diff(back) > 0)
    with Image.open(out / "snapshots.png") as im:
        assert im.size[0] > 600 and im.size[1] > 200
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == samples
    # nothing left under a temporary name
    assert sorted(p.name for p in out.iterdir()) == [
        "animation.gif", "snapshots.png", "trajectories.csv"
    ]


@pytest.mark.parametrize(
    "args, words",
    [
        (["--dt", "0"], "--dt"),
        (["--dt", "-1"], "--dt"),
        (["--duration", "nan"], "--duration"),
        (["--robots", "0"], "--robots"),
        (["--dt", "10", "--duration", "1"], "--dt"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, words):
    rc = main(["simulate", "ellipse", "--out", str(tmp_path / "x"), *args])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("securezone: error:") and words in err
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_unknown_scenario_is_a_usage_error(tmp_path):
    assert main(["simulate", "swarm", "--out", str(tmp_path)]) == 2


def test_out_must_be_a_folder(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["simulate", "circle", "--out", str(f), "--duration", "1"]) == 2
    assert "not a folder" in capsys.readouterr().err
