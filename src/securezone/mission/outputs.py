"""What a mission writes: maps, animation, zones, tracks, the world and the run record.

``summary.json``, ``map.png``, ``animation.gif`` (or ``.mp4`` with ffmpeg), ``frames.png``
(four frames of it), ``area.png``, ``secure_zone.geojson`` (lon/lat), ``world.geojson``
(the sea O the run used, lon/lat, with its mouth line), ``tracks.csv``
(``t,robot,lon,lat``, or ``x,y`` for a metric world), ``run.json`` / ``run.npz`` (for
``securezone escape`` and ``audit``) and ``scenario.json`` (the scenario as run).
"""

import json

import numpy as np

from .scenario import Scenario

__all__ = ["outside_distance", "write_outputs"]

Array = np.ndarray



def write_outputs(result, world, wr, grid, strategy, fwd, bwd) -> None:
    from ..io import clear_run_outputs, write_geojson, write_json, write_secure_zone, write_tracks
    from ..proof.run import Run
    from ..world.grid import mask_to_geometry

    sc = result.scenario
    out = result.out
    out.mkdir(parents=True, exist_ok=True)
    clear_run_outputs(out)  # never mix two runs' files
    frame = world.frame
    times, positions = result.times, result.positions
    K, n = positions.shape[:2]
    # tracks (lon/lat for a geographic world)
    lon, lat = frame.to_input(positions[..., 0].ravel(), positions[..., 1].ravel())
    # only what was reported (failures drop positions): tracks.csv, run record, GIS fixes
    rep = np.ones(K * n, bool) if result.reported is None else np.asarray(result.reported).ravel()
    tt = np.repeat(times, n)[rep]
    robot = np.tile(np.array([f"r{i:03d}" for i in range(n)]), K)[rep]
    px_rep, py_rep = positions[..., 0].ravel()[rep], positions[..., 1].ravel()[rep]
    lon, lat = np.asarray(lon)[rep], np.asarray(lat)[rep]
    write_tracks(out / "tracks.csv", tt, robot, np.asarray(lon), np.asarray(lat), geographic=frame.geographic)
    # the secure zone at the last time (causal, inner), in the input frame
    geom = mask_to_geometry(grid, fwd.inner)
    props = {"time": float(times[-1]), "approximation": "inner (guaranteed), causal", "cell_m": grid.h,
             "range_m": sc.range_m, "intruder_speed_mps": sc.intruder_speed_mps, "scenario": sc.name}
    write_secure_zone(out / "secure_zone.geojson", world, [(geom, props)])
    # the world the run used (lon/lat for a geographic world), beside tracks.csv
    wfeat = [(world.source if world.source is not None else world.geometry,
              {"name": world.name, "role": "sea O", "scenario": sc.name})]
    if world.mouth is not None:
        wfeat.append((frame.geometry_to_input(world.mouth) if frame.geographic else world.mouth,
                      {"mouth": True, "open_boundary": sc.open_boundary}))
    write_geojson(out / "world.geojson", wfeat)
    # the run record, for escape and audit
    order = np.lexsort((robot, tt))
    Run(world=world, grid=grid, detection_range=sc.range_m, intruder_speed=sc.intruder_speed_mps,
        position_error=sc.position_error_m, times=times, pos_t=tt[order],
        pos_x=px_rep[order], pos_y=py_rep[order], pos_robot=robot[order],
        possible=fwd.possible, possible_backward=None if bwd is None else bwd.possible,
        ).save(out, extra={"command": "run", "scenario": sc.name, "open_boundary": sc.open_boundary,
                           "occlusion": bool(result.summary["occlusion"])})
    write_json(out / "scenario.json", json.loads(sc.model_dump_json()))
    # GIS layers and report.html (causal secure zone, forward pass), as for observe, in a
    # thread beside the pictures (neither reads what the other writes): GEOS and GDAL
    # release the GIL in part (the default run's outputs 2-4 s shorter; with plain disks,
    # whose layers are mostly Python, no shorter)
    from concurrent.futures import ThreadPoolExecutor

    from ..io.exports import frames_from_pass, write_zone_outputs

    summ = result.summary
    params = {k: summ.get(k) for k in ("scenario", "world", "robots", "range_m", "robot_speed_mps",
                                       "intruder_speed_mps", "cell_m", "dt_s", "open_boundary")}

    def gis() -> list[str]:
        frames = frames_from_pass(fwd, wr, sorted(fwd.kept), None)
        return write_zone_outputs(
            out, world=world, world_raster=wr, frames=frames, fix_t=tt, fix_robot=robot,
            fix_x=px_rep, fix_y=py_rep, detection_range_m=sc.range_m,
            summary=summ, params=params, title=_title(sc, summ), positions_at=lambda k: positions[k],
            crs_wkt=frame.crs.to_wkt() if frame.crs is not None else None,
        )

    with ThreadPoolExecutor(1, thread_name_prefix="securezone-gis") as pool:
        layers = pool.submit(gis)
        _write_pictures(result, world, wr, strategy, fwd)
        summ["gis_outputs"] = layers.result()


def _write_pictures(result, world, wr, strategy, fwd) -> None:
    """map.png, area.png, the animation and frames.png."""
    from ..viz import mission as vm

    sc = result.scenario
    out = result.out
    times, positions = result.times, result.positions
    K = positions.shape[0]
    masks = result.masks
    summ = result.summary
    mid = (K - 1) // 2
    # the panels and frames say the summary's fractions (not summed again from each
    # frame's masks: two passes over the grid a frame, 7 s of the 100 m animation)
    causal_km2 = np.asarray(summ["secure_area_km2"], float)
    smooth_km2 = (np.asarray(summ["secure_area_smoothed_km2"], float)
                  if result.backward is not None else causal_km2)
    world_km2 = float(summ["world_area_km2"])

    def fractions(k: int) -> tuple[float, float]:
        return causal_km2[k] / world_km2, max(smooth_km2[k] - causal_km2[k], 0.0) / world_km2

    panels = []
    for k, outer in ((mid, fwd.kept.get(mid, (None, None))[1]), (K - 1, fwd.outer)):
        causal, anti = masks(k)
        panels.append(vm.Panel(t=float(times[k]), secure=causal, outer=outer, anticausal=anti,
                               positions=positions[k], curve=strategy.curve(float(times[k])),
                               fraction=float(fractions(k)[0])))
    vm.save_mission_map(out / "map.png", world, wr, panels, title=_title(sc, summ), dpi=sc.outputs.map_dpi,
                        open_boundary=sc.open_boundary)
    vm.save_area_plot(out / "area.png", times, summ["secure_area_km2"], summ["secure_area_outer_km2"],
                      summ["secure_area_smoothed_km2"], summ["world_area_km2"], title=_title(sc, summ))
    if sc.outputs.animation:
        path = vm.save_mission_animation(out / "animation.gif", world, wr, times, positions, masks,
                                         curve=strategy.curve, frames=sc.outputs.animation_frames,
                                         fps=sc.outputs.animation_fps, open_boundary=sc.open_boundary,
                                         title=sc.name, fractions=fractions)
        summ["animation"] = path.name
    ks = sorted({int(round(f * (K - 1))) for f in (0.1, 0.35, 0.6, 0.85)})
    vm.save_frame_strip(out / "frames.png", world, wr, times, positions, masks, ks, curve=strategy.curve,
                        open_boundary=sc.open_boundary, title=sc.name, fractions=fractions)


def outside_distance(geom, pts: Array, outside: Array) -> Array:
    """Distance (m) from each point flagged ``outside`` to O (0 for the others)."""
    import shapely

    d = np.zeros(len(pts))
    if outside.any():
        d[outside] = shapely.distance(geom, shapely.points(pts[outside]))
    return d


def _title(sc: Scenario, summ: dict) -> str:
    return (f"{sc.name}: {summ['robots']} robots, d = {sc.range_m / 1e3:g} km, "
            f"V ≤ {sc.robot.speed_max_mps:g} m/s, v̄ = {sc.intruder_speed_mps:g} m/s, "
            f"cells {sc.cell_m / 1e3:g} km")
