"""Missions: a scenario file, the fleet, the observer and the smoother (paper section 4).

A mission joins the three parts of the paper the way its section 4 does: a strategy
(section 4.3) gives reference points, the robots (the 4-state unicycle of section 2.2
with speed limits) follow them with the feedback-linearizing law of equation (1), their
positions at the sample times feed the guaranteed observer of equation (2), and the
smoother of section 4.2 adds the anticausal secure zone.

The scenario schema and its loaders are in :mod:`.scenario`, what a mission writes in
:mod:`.outputs`, the barrier's arithmetic with the barrier
(:func:`securezone.fleet.strategies.barrier.barrier_arithmetic`).
``securezone observe DIR/tracks.csv --world W --range D --intruder-speed V --cell H``
recomputes the causal secure zone from the tracks.

Memory: the smoother keeps the possible sets one bit per cell and per sample and per
pass, each sample's plane compressed (:mod:`securezone.observer.planes`): packed alone
they would be ``2 K N / 8`` bytes for ``K`` samples of ``N`` cells (0.87 GB for the
720 samples of the default mission on the 250 m Biscay grid); ``summary.json``'s
``possible_sets_bytes`` is what they hold compressed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..fleet.strategies.barrier import barrier_arithmetic
from ..progress import Progress
from ..units import first_time
from .outputs import outside_distance, write_outputs
from .scenario import Scenario

__all__ = ["MissionResult", "observer_settings", "run_mission"]

Array = np.ndarray


# ---------------------------------------------------------------- running
@dataclass
class MissionResult:
    """What :func:`run_mission` computed (the files are in ``out``)."""

    scenario: Scenario
    summary: dict
    times: Array
    positions: Array  # (K, n, 2) metric
    out: Path
    world: Any = None
    raster: Any = None
    strategy: Any = None
    forward: Any = None  # pipeline.PassResult
    backward: Any = None
    #: (K, n) booleans: the positions that reached the observer (securezone.fleet.failures)
    reported: Any = None

    def masks(self, k: int) -> tuple[Array, Array | None]:
        """Causal secure cells and anticausal-only cells at sample ``k``."""
        from ..observer.pipeline import unpack

        wr = self.raster
        nx = wr.grid.nx
        causal = wr.outer & ~unpack(self.forward.possible[k], nx)
        anti = None
        if self.backward is not None:
            anti = wr.outer & ~unpack(self.backward.possible[k], nx) & ~causal
        return causal, anti


def _near_land_fraction(settings, positions) -> float | None:
    """Fraction of the robot samples that used a line-of-sight footprint (land within d)."""
    if settings.occlusion is None:
        return None
    p = np.asarray(positions, float).reshape(-1, 2)
    err = settings.position_error * settings.scale_max
    near = settings.occlusion.coast.near(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
                                         settings.inner_range + 2.0 * err)
    return float(near.mean()) if len(near) else 0.0


def observer_settings(sc: Scenario, world, grid, *, occlusion: bool | None = None):
    """The observer settings (eq. 2) of scenario ``sc`` on ``world`` and ``grid``: range,
    intruder speed, position error, the frame's scale factors, the open boundary and its
    margin, and line of sight (``occlusion`` overrides the scenario's key)."""
    from ..observer.visibility import world_settings

    return world_settings(
        world, grid.h, detection_range=sc.range_m, intruder_speed=sc.intruder_speed_mps,
        position_error=sc.position_error_m, open_boundary=sc.open_boundary,
        occlusion=sc.occlusion if occlusion is None else occlusion, union=sc.occlusion_union)


def sample_times(sc: Scenario, strategy) -> np.ndarray:
    """The mission's observer sample times (s): ``duration_s``, or with ``auto`` the
    strategy's plan plus ``hold_s``, rounded up to whole samples."""
    if sc.duration_s == "auto":
        plan = strategy.duration
        if plan is None:
            raise InputError(f"strategy {sc.strategy.name!r} has no end: give duration_s")
        duration = plan + sc.hold_s
    else:
        duration = float(sc.duration_s)
    nsamp = max(1, int(math.ceil(duration / sc.dt_s - 1e-9)))
    return sc.dt_s * np.arange(nsamp + 1)


def rehearsal_observer(wr, settings):
    """``observe(times, positions)``: the secure zones (eq. 2) the mission's observer gives
    for robots at ``positions`` (``(K, m, 2)``) at ``times``, one
    :class:`~securezone.fleet.strategies.base.SecureZoneView` per sample (what a
    strategy's rehearsal reads, :meth:`FrontsStrategy.rehearse`)."""
    from ..fleet.strategies import SecureZoneView
    from ..observer.bound import Observer

    def observe(times, positions):
        ob = Observer(wr, settings)
        for k, t in enumerate(times):
            if k == 0:
                ob.start(float(t), positions[0])
            else:
                ob.update(float(t), positions[k])
            yield SecureZoneView(t=float(t), grid=wr.grid, secure=ob.secure_inner(),
                                 fraction=ob.secure_area() / wr.area)

    return observe


def rehearse(strategy, wr, settings, times, progress: bool | None = None) -> float:
    """Run the strategy's rehearsal when it wants one (lookouts); its time (s)."""
    if not getattr(strategy, "wants_rehearsal", False):
        return 0.0
    t0 = time.perf_counter()
    rounds = strategy.params.rehearsals
    bar = Progress(rounds * len(times), "rehearsal", progress)
    observe = rehearsal_observer(wr, settings)

    def counted(times_, positions):
        for zone in observe(times_, positions):
            bar.update(1)
            yield zone

    strategy.rehearse(counted, times)
    bar.close()
    return time.perf_counter() - t0


def run_mission(
    scenario: Scenario,
    out: str | Path,
    *,
    progress: bool | None = None,
    outputs: bool = True,
    concurrent_passes: bool | None = None,
) -> MissionResult:
    """Simulate the fleet, run the observer and the smoother, and write the outputs.

    Parameters
    ----------
    scenario
        The mission (:func:`load_scenario`, :func:`resolve_scenario`).
    out
        Output folder (created).
    progress
        A tqdm bar on stderr with the secured fraction (default: when stderr is a
        terminal).
    outputs
        Write the files (``False``: only compute, for tests and benchmarks).
    concurrent_passes
        Run the smoother's backward pass in a process of its own beside the forward pass
        (:func:`securezone.observer.pipeline.run_smoother`; the same result); ``None``:
        when the passes are large enough and the machine has two cores.

    Returns
    -------
    MissionResult

    Long because the mission's loop (strategy, tracking, failures, reports, online
    observer) and the summary share the fleet's arrays; the scenario, the outputs
    and the passes are in their own modules.
    """
    from ..fleet.control.tracking import TrackingGains
    from ..fleet.dynamics import Unicycle, UnicycleParams
    from ..fleet.simulate import step_tracking
    from ..fleet.strategies import MissionContext, SecureZoneView, make_strategy
    from ..observer.pipeline import run_pass, run_smoother
    from ..world.grid import Grid, rasterize
    from ..world.sea import load_world

    t_start = time.perf_counter()
    sc = scenario
    out = Path(out)
    if outputs:
        from ..io import check_output_folder

        check_output_folder(out)  # before hours of computing, not after
    world = load_world(sc.world_spec())
    if sc.open_boundary and world.mouth is None:
        raise InputError(f"open_boundary is set but world {sc.world!r} has no mouth line")
    grid = Grid.covering(world.bounds, sc.cell_m)
    wr = rasterize(grid, world.geometry)
    frame = world.frame
    settings = observer_settings(sc, world, grid)
    # --- the strategy, with what the mission's arithmetic says
    params = sc.strategy.params()
    arith = None
    if sc.strategy.name == "barrier":
        arith = barrier_arithmetic(sc.range_m, grid.h, sc.waist_cells, sc.dt_s, sc.intruder_speed_mps,
                                   sc.position_error_m, frame.scale_min)
        if arith["max_advance_speed"] <= 0:
            raise InputError(
                f"dt_s = {sc.dt_s:g} s is too long: in one step an intruder at {sc.intruder_speed_mps:g} "
                f"m/s crosses more than the chain's {arith['waist']:.0f} m waist; sample more often"
            )
        params.setdefault("reference_speed", 0.85 * sc.robot.speed_max_mps)
        params.setdefault("max_spacing", arith["max_spacing"])
        params.setdefault("max_advance_speed", arith["max_advance_speed"])
        loiter = float(params.get("loiter_radius", 300.0))
        params.setdefault("seal_radius", arith["d_eff"] - loiter - grid.h)
        if params["reference_speed"] >= sc.robot.speed_max_mps:
            raise InputError(
                f"strategy.reference_speed ({params['reference_speed']:g} m/s) must be below the "
                f"robots' speed_max_mps ({sc.robot.speed_max_mps:g}): the controller needs a margin"
            )
    strategy = make_strategy(sc.strategy.name, params)
    strategy.configure(MissionContext(
        range_m=sc.range_m, cell_m=grid.h, dt_s=sc.dt_s, intruder_speed_mps=sc.intruder_speed_mps,
        speed_max_mps=sc.robot.speed_max_mps, waist_cells=sc.waist_cells,
        position_error_m=sc.position_error_m, scale_min=frame.scale_min, open_boundary=sc.open_boundary))
    x = strategy.reset(world, sc.robots, t0=0.0)
    times = sample_times(sc, strategy)
    nsamp = len(times) - 1
    per = int(round(sc.dt_s / sc.control_dt_s))
    sub = max(1, int(math.ceil(sc.control_dt_s / sc.max_substep_s - 1e-9)))
    rs = sc.robot
    dyn = Unicycle(UnicycleParams(speed_min=rs.speed_min_mps, speed_max=rs.speed_max_mps,
                                  turn_rate_max=rs.turn_rate_max_radps, accel_max=rs.accel_max_mps2))
    gains = TrackingGains(kp=rs.gains.kp, kd=rs.gains.kd, heading_gain=rs.gains.heading_gain)
    n = sc.robots
    passes = 2 if sc.smoother else 1
    t_rehearsal = rehearse(strategy, wr, settings, times, progress)
    if getattr(strategy, "wants_rehearsal", False):
        x = strategy.initial_states(x)
    # a strategy that reads the secure zone runs the forward pass online, in the fleet loop
    bar = Progress(nsamp + (passes - strategy.needs_secure_zone) * (nsamp + 1), "mission", progress)
    world_area = wr.area
    # --- the fleet (strategy -> references -> eq. (1) -> positions at the sample times)
    positions = np.empty((nsamp + 1, n, 2))
    positions[0] = x[:, :2]
    # what reaches the observer and the run record (failures: securezone.fleet.failures)
    from ..fleet.failures import position_errors, reported_mask, stopped_mask

    reported = reported_mask(sc.failures, times, n)
    # per-report error bounds: a drifting robot sees a disk of d - error_m (None: none drift)
    errors = (position_errors(sc.failures, times, n, sc.position_error_m)
              if any(f.kind == "drift" for f in sc.failures) else None)

    def errs(k: int):
        return None if errors is None else errors[k][reported[k]]
    track_err = 0.0
    online = None
    view = None
    # what the strategy may read: the last *reported* state of each robot (a silent robot's
    # last report, nothing new from a stopped one); each robot's own state enters only its
    # own tracking law (step_tracking)
    known = x.copy()
    strategy.report(0.0, reported[0].copy(), known.copy())
    # samples whose masks the outputs draw (the GIS layers' frames, securezone.io.exports)
    keep = sorted({nsamp // 2, nsamp})
    if outputs:
        from ..io.exports import frame_indices

        keep = sorted(set(keep) | set(frame_indices(nsamp + 1, grid.ny * grid.nx, max_bytes=1e8 / passes)
                                      .tolist()))
    recorder, t_online = None, 0.0
    if strategy.needs_secure_zone:
        from ..observer.bound import Observer
        from ..observer.pipeline import PassRecorder

        online = Observer(wr, settings)
        online.start(0.0, x[reported[0], :2], errors=errs(0))
        # the online observer is the forward pass: recorded, not run again afterwards
        recorder = PassRecorder(online.model, times, keep=keep, store_possible=True)
        recorder.record(0, online.state)
    t0_fleet = time.perf_counter()
    try:
        for k in range(nsamp):
            for j in range(per):
                t = times[k] + j * sc.control_dt_s
                if online is not None and (view is None or view.t != online.state.t):
                    # the zone changes at samples only: one view per sample
                    view = SecureZoneView(t=online.state.t, grid=grid, secure=online.secure_inner(),
                                          fraction=online.secure_area() / world_area)
                ref = strategy.references(float(t), known.copy(), view)
                held = stopped_mask(sc.failures, float(t), n) if sc.failures else None
                if j == 0:  # a stopped robot is not tracking: leave it out
                    off = np.linalg.norm(ref.w - x[:, :2], axis=1)
                    if held is not None:
                        off = off[~held]
                    track_err = max(track_err, float(np.max(off, initial=0.0)))
                x_held = x[held].copy() if held is not None and held.any() else None
                x = step_tracking(x, float(t), sc.control_dt_s, ref, dyn, gains, sub)
                if x_held is not None:  # a stopped robot holds its position
                    x[held] = x_held
            positions[k + 1] = x[:, :2]
            known[reported[k + 1]] = x[reported[k + 1]]
            strategy.report(float(times[k + 1]), reported[k + 1].copy(), known.copy())
            if online is not None:
                t1 = time.perf_counter()
                online.update(float(times[k + 1]), x[reported[k + 1], :2], errors=errs(k + 1))
                recorder.record(k + 1, online.state)
                t_online += time.perf_counter() - t1
            if bar is not None:
                bar.set_postfix_str(f"fleet t={times[k + 1] / 3600:.1f} h", refresh=False)
                bar.update(1)
        fleet_s = time.perf_counter() - t0_fleet - t_online  # the online observer counts as the observer
        if not np.isfinite(positions).all():
            raise InputError("the fleet simulation diverged: lower the gains or max_substep_s")

        # --- the observer (eq. 2) and the smoother (section 4.2)
        def cb(stage):
            what = "anticausal" if stage == "backward" else "secured"

            def f(k, t, frac):
                if bar is not None:
                    bar.set_postfix_str(f"{stage} t={t / 3600:.1f} h, {what} {100 * frac:.1f}%",
                                        refresh=False)
                    bar.update(1)
            return f

        t0_obs = time.perf_counter()
        pos_list = [positions[k][reported[k]] for k in range(nsamp + 1)]
        err_list = None if errors is None else [errs(k) for k in range(nsamp + 1)]
        online_fwd = None if recorder is None else recorder.result(online.state, t_online)
        if sc.smoother:
            res = run_smoother(wr, settings, times, pos_list, keep=keep,
                               progress=lambda stage, k, t, f: cb(stage)(k, t, f), errors=err_list,
                               forward=online_fwd, concurrent=concurrent_passes)
            fwd, bwd = res.forward, res.backward
            smoothed = res.smoothed_area
        elif online_fwd is not None:
            fwd, bwd, smoothed = online_fwd, None, None
        else:
            fwd = run_pass(wr, settings, times, pos_list, keep=keep, store_possible=True,
                           progress=cb("forward"), errors=err_list)
            bwd, smoothed = None, None
        observer_s = time.perf_counter() - t0_obs + t_online
    finally:
        if bar is not None:
            bar.close()
    # --- summary
    warn = None
    if track_err > 0.1 * sc.range_m:
        warn = (f"a robot was {track_err:.0f} m from its reference point (more than a tenth of d): "
                "the plan assumed the robots on their points; check the robot limits and gains")
    area = fwd.secure_area
    t_last = float(times[-1])
    v_max = rs.speed_max_mps
    swept_max = 2.0 * n * sc.range_m * v_max * np.maximum(times, 1e-9)
    from shapely import contains_xy

    onland = ~contains_xy(world.geometry, positions[..., 0].ravel(), positions[..., 1].ravel())
    # (measured once: on a real coast each of the two uses took 0.6 s)
    off_sea = outside_distance(world.geometry, positions.reshape(-1, 2), onland)
    far = off_sea > grid.h
    frac = area / world_area
    t95 = first_time(times, frac, 0.95)
    k_eff = int(np.searchsorted(times, t95)) if t95 is not None else len(times) - 1
    sweep_rate = 2.0 * n * sc.range_m * v_max  # m²/s, the fleet's sweep limit
    empty = None
    if fwd.possible is not None:
        none_left = ~fwd.possible.nonempty()
        empty = float(times[int(np.argmax(none_left))]) if none_left.any() else None
    summary: dict[str, Any] = {
        "scenario": sc.name,
        "world": sc.world,
        "world_area_km2": world_area / 1e6,
        "robots": n,
        "range_m": sc.range_m,
        "robot_speed_mps": v_max,
        "intruder_speed_mps": sc.intruder_speed_mps,
        "cell_m": grid.h,
        "dt_s": sc.dt_s,
        "open_boundary": sc.open_boundary,
        "occlusion": settings.occlusion is not None,
        "occlusion_near_land_fraction": _near_land_fraction(settings, positions),
        "times_s": [float(t) for t in times],
        "secure_area_km2": [float(a) / 1e6 for a in area],
        "secure_area_outer_km2": [float(a) / 1e6 for a in fwd.secure_area_outer],
        "secure_area_smoothed_km2": None if smoothed is None else [float(a) / 1e6 for a in smoothed],
        "secured_fraction_final": float(area[-1] / world_area),
        "secured_fraction_outer_final": float(fwd.secure_area_outer[-1] / world_area),
        "secured_fraction_smoothed_final": None if smoothed is None else float(smoothed[-1] / world_area),
        "time_to_80_percent_s": first_time(times, area / world_area, 0.8),
        "time_to_80_percent_smoothed_s": (None if smoothed is None
                                          else first_time(times, smoothed / world_area, 0.8)),
        "time_to_95_percent_s": t95,
        "sweep_limit_s": float(world_area / sweep_rate),
        "sweep_efficiency": float(area[k_eff] / swept_max[k_eff]),
        "sweep_efficiency_note": ("secured area / (2 n d V t), V = robot_speed_mps, at time_to_95_percent_s "
                                  "(the last time when 95% is not reached): sweep_limit_s / t at 95%"),
        "robot_hours": float(n * t_last / 3600.0),
        "robot_hours_to_95_percent": None if t95 is None else float(n * t95 / 3600.0),
        "time_to_capture_s": empty,
        "duration_s": t_last,
        "samples": int(nsamp + 1),
        "grid": [int(grid.ny), int(grid.nx)],
        # held in memory, compressed (observer.planes); packed alone they would be K N / 8 a pass
        "possible_sets_bytes": int(fwd.possible.nbytes + (0 if bwd is None else bwd.possible.nbytes)),
        "robots_on_land_fraction": float(far.mean()),
        "robots_on_land_note": "robot positions more than one cell (cell_m) outside O",
        "robots_outside_sea_fraction": float(onland.mean()),
        "robot_distance_outside_max_m": float(off_sea.max(initial=0.0)),
        "max_tracking_error_m": track_err,
        "tracking_warning": warn,
        "strategy": strategy.info(),
        "arithmetic": arith,
        "fleet_s": fleet_s,
        "rehearsal_s": t_rehearsal,
        "observer_s": observer_s,
    }
    from ..io.exports import summary_common

    shared = summary_common(
        times=times, secure_area_m2=area, secure_area_outer_m2=fwd.secure_area_outer,
        world_area_m2=world_area,
        cell_m=grid.h, grid_shape=grid.shape, range_m=sc.range_m, intruder_speed_mps=sc.intruder_speed_mps,
        position_error_m=sc.position_error_m, open_boundary=sc.open_boundary, epoch0=None,
    )
    summary.update({k: v for k, v in shared.items() if k not in summary})  # one schema with observe
    summary["command"] = "run"
    from ..fleet.failures import area_lost, describe

    summary["failures"] = describe(sc.failures, t_last)
    summary["area_lost_km2"] = area_lost(times, area, sc.failures) / 1e6
    summary["recovered"] = bool(area[-1] / world_area >= 0.95)
    result = MissionResult(scenario=sc, summary=summary, times=times, positions=positions, out=out,
                           world=world, raster=wr, strategy=strategy, forward=fwd, backward=bwd,
                           reported=reported)
    if outputs:
        write_outputs(result, world, wr, grid, strategy, fwd, bwd)
    summary["elapsed_s"] = time.perf_counter() - t_start
    if outputs:
        from ..io import write_json

        write_json(out / "summary.json", summary)
    return result
