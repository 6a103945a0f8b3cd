"""Tracks CSV reading: clear one-line errors naming file and line."""

import numpy as np
import pytest

from securezone.errors import InputError
from securezone.io import atomic_path, read_tracks, write_tracks


def _write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, line, what",
    [
        ("", 1, "empty"),
        ("t,robot,x\n0,a,1\n", 1, "x,y"),
        ("t,x,y\n0,1,2\n", 1, "robot"),
        ("t,robot,x,y\n0,a,1,2\n1,a,abc,2\n", 3, "not a number"),
        ("t,robot,x,y\n0,a,1,2\n1,a,nan,2\n", 3, "finite"),
        ("t,robot,x,y\n0,a,1,2\n0,a,3,4\n", 3, "two rows"),
        ("t,robot,x,y\n", 2, "no data"),
        ("t,robot,lon,lat\n0,a,200,10\n", 2, "out of range"),
        ("t,robot,x,y\n0,a,1\n", 2, "fields"),
    ],
)
def test_bad_tracks_name_file_and_line(tmp_path, text, line, what):
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as e:
        read_tracks(p)
    msg = str(e.value)
    assert f"{p}:{line}:" in msg and what in msg
    assert "\n" not in msg


def test_tracks_round_trip_and_grouping(tmp_path):
    p = tmp_path / "tr.csv"
    write_tracks(
        p,
        [0, 0, 5, 7.5],
        ["a", "b", "a", "b"],
        [1.0, 2.0, 3.0, 4.0],
        [5.0, 6.0, 7.0, 8.0],
        geographic=False,
    )
    tr = read_tracks(p)
    np.testing.assert_array_equal(tr.times, [0, 5, 7.5])
    groups = tr.positions_by_time()
    assert [len(g) for g in groups] == [2, 1, 1]
    np.testing.assert_allclose(groups[2], [[4.0, 8.0]])


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.json"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
