"""A Run survives save and load unchanged (lon/lat and metric worlds, with and without sets)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from securezone.errors import InputError
from securezone.observer import ObserverSettings
from securezone.observer.pipeline import run_pass
from securezone.proof.run import PossibleSets, Run
from securezone.world.grid import Grid, rasterize
from securezone.world.sea import World


def _run(world: World, store: bool) -> Run:
    grid = Grid.covering(world.bounds, 200.0)
    wr = rasterize(grid, world.geometry)
    x0, y0, x1, y1 = world.bounds
    times = np.arange(6) * 60.0
    pos = [np.array([[x0 + (x1 - x0) * (0.2 + 0.1 * k), (y0 + y1) / 2]]) for k in range(6)]
    s = ObserverSettings(detection_range=900.0, intruder_speed=1.0)
    res = run_pass(wr, s, times, pos, store_possible=True)
    return Run(world=world, grid=grid, detection_range=900.0, intruder_speed=1.0,
               position_error=0.0, times=times, pos_t=times, pos_x=np.array([p[0, 0] for p in pos]),
               pos_y=np.array([p[0, 1] for p in pos]), pos_robot=np.array(["a"] * 6),
               possible=res.possible if store else None, meta={"command": "test"})


@pytest.mark.parametrize("geographic", [False, True])
@pytest.mark.parametrize("store", [True, False])
def test_save_load_roundtrip(tmp_path, geographic, store):
    if geographic:
        world = World.from_lonlat(shapely.box(-4.6, 48.3, -4.5, 48.36), name="box")
    else:
        world = World.from_bbox(0, 0, 8000, 5000)
    run = _run(world, store)
    run.save(tmp_path, extra={"open_boundary": False})
    back = Run.load(tmp_path)
    assert back.path == tmp_path and back.meta["command"] == "test"
    assert back.grid == run.grid and back.detection_range == run.detection_range
    assert back.world.geometry.equals_exact(run.world.geometry, 0.0)
    assert back.world.frame.geographic == geographic
    for name in ("times", "pos_t", "pos_x", "pos_y", "pos_robot"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    sets = PossibleSets(back)  # recomputed by the observer when the run kept only the tracks
    ref = PossibleSets(_run(world, True))
    for k in range(len(run.times)):
        np.testing.assert_array_equal(sets.mask(k), ref.mask(k))
    assert sets.mask(0).shape == run.grid.shape
    assert sets.secure(5).sum() > sets.secure(0).sum() > 0  # the robot swept something


def test_load_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(InputError, match="not a securezone run folder"):
        Run.load(tmp_path)


# --- run folders stored before issue 13 (format /1: uncompressed packed sets) ----------
def _rewrite(folder, fmt: str, sets: dict[str, np.ndarray]) -> None:
    """Replace ``folder``'s stored possible sets by ``sets`` (``run.npz`` arrays) and its
    format by ``fmt``, as an older version of the code wrote them."""
    import json

    z = dict(np.load(folder / "run.npz"))
    for key in [k for k in z if k.startswith("possible")]:
        del z[key]
    np.savez_compressed(folder / "run.npz", **z, **sets)
    meta = json.loads((folder / "run.json").read_text())
    meta["format"] = fmt
    (folder / "run.json").write_text(json.dumps(meta))


def _rewrite_as_format_1(folder, forward_masks, backward_masks) -> None:
    """Rewrite ``folder``'s record the way the code before issue 13 stored it: the packed
    masks (``np.packbits`` of the given bool masks) as ``possible`` / ``possible_backward``
    (K, ny, ceil(nx/8)) arrays, and format ``securezone-run/1``."""
    sets = {"possible": np.stack([np.packbits(m, axis=1) for m in forward_masks])}
    if backward_masks is not None:
        sets["possible_backward"] = np.stack([np.packbits(m, axis=1) for m in backward_masks])
    _rewrite(folder, "securezone-run/1", sets)


def _rewrite_as_format_2(folder, forward_masks, backward_masks) -> None:
    """Rewrite ``folder``'s record as the third round of issue 13 stored it: each packed
    plane one zlib stream of the whole plane, end to end, and format ``securezone-run/2``."""
    import zlib

    sets = {}
    for name, masks in (("possible", forward_masks), ("possible_backward", backward_masks)):
        if masks is None:
            continue
        chunks = [zlib.compress(np.packbits(m, axis=1).tobytes(), 1) for m in masks]
        sets[f"{name}_planes"] = np.frombuffer(b"".join(chunks), np.uint8)
        sets[f"{name}_offsets"] = np.concatenate([[0], np.cumsum([len(c) for c in chunks])]).astype(np.int64)
    _rewrite(folder, "securezone-run/2", sets)


@pytest.fixture(scope="module")
def old_and_new(tmp_path_factory):
    """The same smoothed run stored the new way and the old way (from the pass's masks)."""
    from oracles import escape_cases as ec
    from securezone.observer.pipeline import run_smoother

    base = tmp_path_factory.mktemp("formats")
    new = ec.smoothed_case_run(ec.line_case(), base / "new")
    run = Run.load(new)
    wr = rasterize(run.grid, run.world.geometry)
    s = ObserverSettings(detection_range=run.detection_range, intruder_speed=run.intruder_speed)
    pos = [run.positions_at(k) for k in range(len(run.times))]
    K = len(run.times)
    sm = run_smoother(wr, s, run.times, pos, keep=range(K))
    fwd = [wr.outer & ~sm.forward.kept[k][0] for k in range(K)]
    bwd = [wr.outer & ~sm.backward.kept[k][0] for k in range(K)]
    import shutil

    old = base / "old"
    shutil.copytree(new, old)
    _rewrite_as_format_1(old, fwd, bwd)
    mid = base / "mid"
    shutil.copytree(new, mid)
    _rewrite_as_format_2(mid, fwd, bwd)
    return old, new, fwd, bwd, mid


def test_old_and_new_run_folders_read_alike(old_and_new):
    from securezone.observer.planes import PackedPlanes
    from securezone.proof.run import FORMAT

    old, new, fwd, bwd, mid = old_and_new
    a, b, m = Run.load(old), Run.load(new), Run.load(mid)
    assert a.meta["format"] == "securezone-run/1" and b.meta["format"] == FORMAT == "securezone-run/3"
    assert m.meta["format"] == "securezone-run/2"
    assert isinstance(a.possible, np.ndarray) and isinstance(b.possible, PackedPlanes)
    for run in (a, b, m):
        sets = PossibleSets(run)
        assert sets.smoothed
        for k in range(len(a.times)):
            for smoothed in (False, True):
                ref = fwd[k] & bwd[k] if smoothed else fwd[k]
                np.testing.assert_array_equal(sets.mask(k, smoothed=smoothed), ref)
                np.testing.assert_array_equal(run.possible_mask(k, smoothed=smoothed), ref)
    # older runs saved again are stored the new way, with the same planes
    for run, name in ((a, "resaved1"), (m, "resaved2")):
        run.save(old.parent / name)
        c = Run.load(old.parent / name)
        assert c.meta["format"] == FORMAT and isinstance(c.possible_backward, PackedPlanes)
        for k in range(len(a.times)):
            np.testing.assert_array_equal(c.possible[k], np.packbits(fwd[k], axis=1))
            np.testing.assert_array_equal(c.possible_backward[k], np.packbits(bwd[k], axis=1))


def test_escape_and_audit_read_old_and_new_runs_alike(old_and_new):
    from securezone.proof.audit import audit
    from securezone.proof.escape import escape_map

    old, new, _, _, _ = old_and_new
    a, b = Run.load(old), Run.load(new)
    k = len(a.times) // 2
    ea, eb = escape_map(a, k, samples=30, seed=1), escape_map(b, k, samples=30, seed=1)
    np.testing.assert_array_equal(ea.possible, eb.possible)
    assert ea.summary == eb.summary and ea.summary["witness_in_secure"] == 0
    ra, rb = audit(a, intruders=100, seed=2), audit(b, intruders=100, seed=2)
    assert ra.inside_secure_zone == rb.inside_secure_zone == 0
    assert (ra.detected, ra.undetected) == (rb.detected, rb.undetected)


def test_load_refuses_an_unknown_format(tmp_path):
    import json

    world = World.from_bbox(0, 0, 8000, 5000)
    _run(world, True).save(tmp_path)
    meta = json.loads((tmp_path / "run.json").read_text())
    meta["format"] = "securezone-run/99"
    (tmp_path / "run.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="unknown run format"):
        Run.load(tmp_path)


def test_load_refuses_damaged_planes(tmp_path):
    world = World.from_bbox(0, 0, 8000, 5000)
    _run(world, True).save(tmp_path)
    z = dict(np.load(tmp_path / "run.npz"))
    z["possible_offsets"] = z["possible_offsets"][:-1]  # no longer ends at the data's end
    np.savez_compressed(tmp_path / "run.npz", **z)
    with pytest.raises(InputError, match="damaged"):
        Run.load(tmp_path)

