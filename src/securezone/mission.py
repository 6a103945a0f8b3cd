"""Missions: a scenario file, the fleet, the observer and the smoother (paper section 4).

A mission joins the three parts of the paper the way its section 4 does: a strategy
(section 4.3) gives reference points, the robots (the 4-state unicycle of section 2.2
with speed limits) follow them with the feedback-linearizing law of equation (1), their
positions at the sample times feed the guaranteed observer of equation (2), and the
smoother of section 4.2 adds the anticausal secure zone.

Scenario files
--------------
YAML or TOML, validated by :class:`Scenario` (pydantic, frozen, unknown keys refused).
An error names the file, the key and the line (:func:`load_scenario`). Built-in
scenarios live in ``securezone/data/scenarios/*.yaml`` (:func:`builtin_scenarios`);
``biscay`` is the default mission.

Outputs (:func:`run_mission`)
-----------------------------
``summary.json``, ``map.png``, ``animation.gif`` (or ``.mp4`` with ffmpeg), ``frames.png``
(four frames of it), ``area.png``, ``secure_zone.geojson`` (lon/lat), ``world.geojson``
(the sea O the run used, lon/lat, with its mouth line), ``tracks.csv``
(``t,robot,lon,lat``, or ``x,y`` for a metric world), ``run.json`` / ``run.npz`` (for
``securezone escape`` and ``audit``) and ``scenario.json`` (the scenario as run).
``securezone observe DIR/tracks.csv --world W --range D --intruder-speed V --cell H``
recomputes the causal secure zone from the tracks.

Memory: the smoother keeps the possible sets one bit per cell and per sample and per
pass, ``2 K N / 8`` bytes for ``K`` samples of ``N`` cells: a 7-day mission sampled every
10 minutes on the 1 km Biscay grid (1,009 samples, 306,656 cells) keeps 77 MB.
"""

from __future__ import annotations

import importlib.resources
import json
import math
import re
import sys
import time
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator

from .errors import InputError
from .failures import Failure

__all__ = [
    "RobotSpec",
    "Scenario",
    "MissionResult",
    "builtin_scenarios",
    "load_scenario",
    "resolve_scenario",
    "parse_duration",
    "barrier_arithmetic",
    "run_mission",
]

Array = np.ndarray

#: One week: the longest mission the built-in scenarios simulate.
WEEK_S = 7 * 86400.0

_UNITS = {"s": 1.0, "sec": 1.0, "min": 60.0, "h": 3600.0, "hr": 3600.0, "d": 86400.0, "day": 86400.0,
          "days": 86400.0}


def parse_duration(value: Any) -> float:
    """Seconds from a number or a string such as ``"600 s"``, ``"10 min"``, ``"5.5 d"``."""
    if isinstance(value, bool):
        raise ValueError("expected a duration (a number of seconds, or e.g. '10 min', '5 d')")
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str):
        m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*([a-z]*)\s*", value)
        if m:
            try:
                num = float(m.group(1))
            except ValueError:
                num = None
            unit = m.group(2) or "s"
            if num is not None and unit in _UNITS:
                return num * _UNITS[unit]
    raise ValueError(f"{value!r} is not a duration: give seconds, or a number with s, min, h or d")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Gains(_Strict):
    """Gains of equation (1): ``u = A^-1 (kp (w - y) + kd (w' - y') + w'')``."""

    kp: float = Field(0.01, gt=0, description="position gain (1/s²)")
    kd: float = Field(0.2, gt=0, description="velocity gain (1/s)")


class RobotSpec(_Strict):
    """The robots: the 4-state unicycle of section 2.2 with limits, and equation (1)."""

    speed_max_mps: float = Field(2.0, gt=0)
    speed_min_mps: float = Field(0.05, ge=0)
    turn_rate_max_radps: float = Field(0.1, gt=0)
    accel_max_mps2: float = Field(0.05, gt=0)
    gains: Gains = Gains()

    @field_validator("speed_min_mps")
    @classmethod
    def _speeds(cls, v: float, info: ValidationInfo) -> float:
        vmax = info.data.get("speed_max_mps")
        if vmax is not None and v >= vmax:
            raise ValueError(f"must be below speed_max_mps ({vmax:g})")
        return v


class StrategySpec(BaseModel):
    """``name`` and the strategy's own parameters (checked by the strategy)."""

    model_config = ConfigDict(extra="allow", frozen=True)
    name: str = "barrier"

    def params(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class OutputSpec(_Strict):
    """What the outputs look like."""

    animation_frames: int = Field(120, ge=2, le=600)
    animation_fps: int = Field(12, ge=1, le=60)
    animation: bool = True
    map_dpi: int = Field(110, ge=40, le=400)


class Scenario(_Strict):
    """A mission (validated scenario file).

    Attributes
    ----------
    name, description
        Labels.
    world
        A built-in world name (``biscay``) or a GeoJSON path (relative to the file).
    open_boundary
        Intruders may also enter through the world's mouth line at every step.
    occlusion
        Land blocks detection: a robot with land within ``range_m`` sees only what its
        line of sight reaches (:mod:`securezone.observer.visibility`); ``false``: the
        paper's plain disks.
    robots
        Fleet size ``n``.
    range_m
        Detection range ``d`` (eq. 11).
    position_error_m
        Bound on each robot's position error.
    robot
        :class:`RobotSpec`.
    intruder_speed_mps
        ``vbar`` (eq. 13).
    dt_s
        Observer sample period (positions are recorded every ``dt_s``).
    control_dt_s, max_substep_s
        Period of the strategy and of the controller's reference update, and the longest
        RK4 sub-step.
    duration_s
        Mission length, or ``"auto"``: the strategy's plan plus ``hold_s``.
    hold_s
        Time simulated after the plan when ``duration_s`` is ``auto``.
    cell_m
        Observer cell size ``h``.
    waist_cells
        Thickness (cells) the chain's overlaps must have (the raster is pessimistic at
        thin waists).
    smoother
        Run the backward pass too (section 4.2).
    strategy
        ``name`` and parameters.
    failures
        Robots that stop, go silent or drift (:class:`securezone.failures.Failure`).
    """

    name: str = "mission"
    description: str = ""
    world: str = "biscay"
    open_boundary: bool = False
    occlusion: bool = True
    robots: int = Field(100, ge=1, le=100000)
    range_m: float = Field(6000.0, gt=0)
    position_error_m: float = Field(0.0, ge=0)
    robot: RobotSpec = RobotSpec()
    intruder_speed_mps: float = Field(1.0, ge=0)
    dt_s: float = Field(600.0, gt=0)
    control_dt_s: float = Field(30.0, gt=0)
    max_substep_s: float = Field(10.0, gt=0)
    duration_s: float | Literal["auto"] = "auto"
    hold_s: float = Field(3600.0, ge=0)
    cell_m: float = Field(1000.0, gt=0)
    waist_cells: float = Field(5.0, ge=1)
    smoother: bool = True
    strategy: StrategySpec = StrategySpec()
    outputs: OutputSpec = OutputSpec()
    #: injected faults (:mod:`securezone.failures`): stop, silent, drift
    failures: list[Failure] = []
    #: folder of the scenario file (for relative world paths); not a file key
    base_dir: str | None = Field(None, exclude=True)

    @field_validator("dt_s", "control_dt_s", "max_substep_s", "hold_s", mode="before")
    @classmethod
    def _dur(cls, v):
        return parse_duration(v)

    @field_validator("duration_s", mode="before")
    @classmethod
    def _duration(cls, v):
        if isinstance(v, str) and v.strip() == "auto":
            return "auto"
        d = parse_duration(v)
        if not d > 0:
            raise ValueError("duration_s must be positive (or auto)")
        return d

    @field_validator("control_dt_s")
    @classmethod
    def _steps(cls, v: float, info: ValidationInfo) -> float:
        dt = info.data.get("dt_s")
        if dt is not None:
            k = dt / v
            if abs(k - round(k)) > 1e-9 or round(k) < 1:
                raise ValueError(f"dt_s ({dt:g} s) must be a whole multiple of control_dt_s ({v:g} s)")
        return v

    @field_validator("max_substep_s")
    @classmethod
    def _substep(cls, v: float, info: ValidationInfo) -> float:
        robot = info.data.get("robot")
        if robot is not None and v * robot.turn_rate_max_radps > 1.0 + 1e-9:
            raise ValueError(
                f"{v:g} s sub-steps let a robot turn {v * robot.turn_rate_max_radps:.2g} rad in one "
                f"step (robot.turn_rate_max_radps = {robot.turn_rate_max_radps:g}): at most 1 rad, "
                "or a saturated robot spins in circles; use shorter sub-steps"
            )
        return v

    @field_validator("position_error_m")
    @classmethod
    def _error(cls, v: float, info: ValidationInfo) -> float:
        d = info.data.get("range_m")
        if d is not None and v >= d:
            raise ValueError(f"must be smaller than range_m ({d:g})")
        return v

    def world_spec(self) -> str:
        """The world as :func:`securezone.world.load_world` takes it."""
        from .world import BUILTIN_WORLDS

        if self.world in BUILTIN_WORLDS or self.base_dir is None:
            return self.world
        p = Path(self.world)
        return str(p if p.is_absolute() else Path(self.base_dir) / p)


# ---------------------------------------------------------------- scenario files
def _yaml_lines(text: str, path: str) -> dict[tuple, int]:
    """Line (1-based) of every key and list item of a YAML document, by key path."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        raise InputError(f"not valid YAML: {e.problem or e}", path, mark.line + 1 if mark else None) from None
    lines: dict[tuple, int] = {}

    def walk(node, prefix: tuple) -> None:
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for k, v in node.value:
                key = k.value
                line = k.start_mark.line + 1
                if key in seen:
                    raise InputError(f"key {'.'.join(map(str, prefix + (key,)))!s} is given twice "
                                     f"(first on line {seen[key]})", path, line)
                seen[key] = line
                lines[prefix + (key,)] = line
                walk(v, prefix + (key,))
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                lines[prefix + (i,)] = v.start_mark.line + 1
                walk(v, prefix + (i,))

    if root is not None:
        walk(root, ())
    return lines


def _toml_line(text: str, loc: tuple) -> int | None:
    """Best-effort line of a key path in a TOML document (tomllib keeps no positions)."""
    keys = [k for k in loc if isinstance(k, str)]
    if not keys:
        return None
    rows = text.splitlines()
    table: list[str] = []
    best = None
    for i, row in enumerate(rows, 1):
        s = row.strip()
        m = re.match(r"^\[+\s*([^\]]+?)\s*\]+", s)
        if m:
            table = [p.strip().strip('"') for p in m.group(1).split(".")]
            if table == keys[: len(table)] and len(table) == len(keys):
                best = best or i
            continue
        m = re.match(r"^([A-Za-z0-9_\-\.\"]+)\s*=", s)
        if m:
            full = table + [p.strip().strip('"') for p in m.group(1).split(".")]
            if full == keys:
                return i
            if full == keys[: len(full)] and best is None:
                best = i
    return best


def _format_loc(loc: tuple) -> str:
    out = ""
    for k in loc:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out or "(top level)"


def _validate(data: Any, path: str, line_of: Callable[[tuple], int | None], base_dir: str | None) -> Scenario:
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise InputError("a scenario must be a mapping of keys (world, robots, range_m, ...)", path, 1)
    if "base_dir" in data:
        raise InputError("unknown key 'base_dir'", path, line_of(("base_dir",)))
    try:
        sc = Scenario(**{**data, "base_dir": base_dir})
    except ValidationError as e:
        errs = e.errors()
        err = errs[0]
        loc = tuple(err["loc"])
        line = None
        for k in range(len(loc), 0, -1):
            line = line_of(loc[:k])
            if line is not None:
                break
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = f"unknown key {loc[-1]!r}"
            known = _known_keys(loc[:-1])
            if known:
                msg += f" (known: {', '.join(known)})"
        elif err["type"] == "missing":
            msg = "missing"
        more = f" (and {len(errs) - 1} more error{'s' if len(errs) > 2 else ''})" if len(errs) > 1 else ""
        raise InputError(f"{_format_loc(loc)}: {msg}{more}", path, line) from None
    for i, f in enumerate(sc.failures):
        if f.robot >= sc.robots:
            loc = ("failures", i, "robot")
            raise InputError(f"{_format_loc(loc)}: robot {f.robot} does not exist (robots = {sc.robots}: "
                             f"give 0 to {sc.robots - 1})", path, line_of(loc) or line_of(("failures", i)))
    # the strategy checks its own parameters: report them with their line too
    from .strategies import StrategyParamError, make_strategy

    try:
        make_strategy(sc.strategy.name, sc.strategy.params())
    except StrategyParamError as e:
        loc = ("strategy", e.key) if e.key else ("strategy", "name")
        raise InputError(f"{_format_loc(loc)}: {e}", path, line_of(loc) or line_of(("strategy",))) from None
    return sc


def _known_keys(prefix: tuple) -> list[str]:
    model: Any = Scenario
    for k in prefix:
        f = getattr(model, "model_fields", {}).get(k)
        if f is None:
            return []
        model = f.annotation
    fields = getattr(model, "model_fields", None)
    if not fields:
        return []
    return sorted(k for k, f in fields.items() if not f.exclude)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a YAML (``.yaml``, ``.yml``) or TOML (``.toml``) scenario file.

    Raises
    ------
    InputError
        Naming the file, the key and its line: syntax errors, unknown keys, values out
        of range.
    """
    path = Path(path)
    name = str(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError("scenario file not found", name) from None
    base = str(path.resolve().parent)
    if path.suffix.lower() == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            m = re.search(r"line (\d+)", str(e))
            line = int(m.group(1)) if m else None
            if line is None and "end of document" in str(e):
                line = len(text.splitlines()) or 1
            raise InputError(f"not valid TOML: {e}", name, line) from None
        return _validate(data, name, lambda loc: _toml_line(text, loc), base)
    lines = _yaml_lines(text, name)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:  # pragma: no cover - compose caught it
        raise InputError(f"not valid YAML: {e}", name) from None
    return _validate(data, name, lines.get, base)


def builtin_scenarios() -> dict[str, Path]:
    """Built-in scenarios: name -> path of the YAML file in the package."""
    folder = importlib.resources.files("securezone") / "data" / "scenarios"
    out = {}
    for entry in folder.iterdir():
        if entry.name.endswith(".yaml"):
            out[entry.name[:-5]] = Path(str(entry))
    return dict(sorted(out.items()))


def resolve_scenario(spec: str | Path | None) -> Scenario:
    """A scenario from a built-in name (default ``biscay``) or a file path."""
    spec = "biscay" if spec is None else spec
    builtins = builtin_scenarios()
    if isinstance(spec, str) and spec in builtins:
        return load_scenario(builtins[spec])
    p = Path(spec)
    if not p.is_file():
        raise InputError(
            f"scenario {str(spec)!r} is neither a built-in scenario ({', '.join(builtins)}) "
            "nor an existing .yaml/.toml file"
        )
    return load_scenario(p)


# ---------------------------------------------------------------- the arithmetic
def barrier_arithmetic(range_m: float, cell_m: float, waist_cells: float, dt_s: float,
                       intruder_speed: float, position_error_m: float = 0.0,
                       scale_min: float = 1.0) -> dict[str, float]:
    """What a closed chain needs on the raster (see :mod:`securezone.strategies.barrier`).

    Returns
    -------
    dict
        ``d_eff`` (m): the radius the inner observer is sure to clear around a robot,
        ``(d - E) scale_min - sqrt(2) h``; ``waist`` (m): the overlap thickness required,
        ``waist_cells * h``; ``max_spacing`` (m): the largest gap between neighbours of the
        chain, ``2 sqrt(d_eff² - waist² / 4)``; ``max_advance_speed`` (m/s): the fastest
        the front may advance so that between two samples it and an intruder close in by
        less than the waist minus two cells, ``(waist - 2 h) / dt - vbar``.
    """
    d_eff = (range_m - position_error_m) * scale_min - math.sqrt(2.0) * cell_m
    waist = waist_cells * cell_m
    if d_eff <= 0.5 * waist:
        raise InputError(
            f"with cells of {cell_m:g} m a detection range of {range_m:g} m leaves an effective "
            f"radius of {d_eff:.0f} m, too small for a {waist_cells:g}-cell waist: use smaller "
            "cells (cell_m) or fewer waist_cells"
        )
    max_spacing = 2.0 * math.sqrt(d_eff**2 - 0.25 * waist**2)
    adv = (waist - 2.0 * cell_m) / dt_s - intruder_speed
    return {"d_eff": d_eff, "waist": waist, "max_spacing": max_spacing,
            "max_advance_speed": adv}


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
    #: (K, n) booleans: the positions that reached the observer (securezone.failures)
    reported: Any = None

    def masks(self, k: int) -> tuple[Array, Array | None]:
        """Causal secure cells and anticausal-only cells at sample ``k``."""
        from .pipeline import unpack

        wr = self.raster
        nx = wr.grid.nx
        causal = wr.outer & ~unpack(self.forward.possible[k], nx)
        anti = None
        if self.backward is not None:
            anti = wr.outer & ~unpack(self.backward.possible[k], nx) & ~causal
        return causal, anti


def _progress(enabled: bool | None, total: int):
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="mission", unit="step", file=sys.stderr, leave=False,
                dynamic_ncols=True)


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
    from .observer import ObserverSettings
    from .observer.visibility import occlusion_of

    frame = world.frame
    return ObserverSettings(
        range=sc.range_m, intruder_speed=sc.intruder_speed_mps, position_error=sc.position_error_m,
        scale_min=frame.scale_min, scale_max=frame.scale_max,
        open_boundary=world.mouth if sc.open_boundary else None,
        open_boundary_margin=world.margin_m,
        occlusion=occlusion_of(world, sc.range_m, grid.h, sc.occlusion if occlusion is None else occlusion),
    )


def run_mission(
    scenario: Scenario,
    out: str | Path,
    *,
    progress: bool | None = None,
    outputs: bool = True,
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

    Returns
    -------
    MissionResult
    """
    from .control.tracking import TrackingGains
    from .dynamics import Unicycle, UnicycleParams
    from .grid import Grid, rasterize
    from .pipeline import run_pass, run_smoother
    from .simulate import step_tracking
    from .strategies import MissionContext, SecureZoneView, make_strategy
    from .world import load_world

    t_start = time.perf_counter()
    sc = scenario
    out = Path(out)
    if outputs:
        from .io import check_output_folder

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
    if sc.duration_s == "auto":
        plan = strategy.duration
        if plan is None:
            raise InputError(f"strategy {sc.strategy.name!r} has no end: give duration_s")
        duration = plan + sc.hold_s
    else:
        duration = float(sc.duration_s)
    nsamp = max(1, int(math.ceil(duration / sc.dt_s - 1e-9)))
    duration = nsamp * sc.dt_s
    times = sc.dt_s * np.arange(nsamp + 1)
    per = int(round(sc.dt_s / sc.control_dt_s))
    sub = max(1, int(math.ceil(sc.control_dt_s / sc.max_substep_s - 1e-9)))
    rs = sc.robot
    dyn = Unicycle(UnicycleParams(speed_min=rs.speed_min_mps, speed_max=rs.speed_max_mps,
                                  turn_rate_max=rs.turn_rate_max_radps, accel_max=rs.accel_max_mps2))
    gains = TrackingGains(kp=rs.gains.kp, kd=rs.gains.kd)
    n = sc.robots
    passes = 2 if sc.smoother else 1
    bar = _progress(progress, nsamp + passes * (nsamp + 1))
    world_area = wr.area
    # --- the fleet (strategy -> references -> eq. (1) -> positions at the sample times)
    positions = np.empty((nsamp + 1, n, 2))
    positions[0] = x[:, :2]
    # what reaches the observer and the run record (failures: securezone.failures)
    from .failures import position_errors, reported_mask, stopped_mask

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
    if strategy.needs_secure_zone:
        from .observer.bound import Observer

        online = Observer(wr, settings)
        online.start(0.0, x[reported[0], :2], errors=errs(0))
    t0_fleet = time.perf_counter()
    try:
        for k in range(nsamp):
            for j in range(per):
                t = times[k] + j * sc.control_dt_s
                if online is not None:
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
                online.update(float(times[k + 1]), x[reported[k + 1], :2], errors=errs(k + 1))
            if bar is not None:
                bar.set_postfix_str(f"fleet t={times[k + 1] / 3600:.1f} h", refresh=False)
                bar.update(1)
        fleet_s = time.perf_counter() - t0_fleet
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

        mid = nsamp // 2
        keep = sorted({mid, nsamp})
        if outputs:  # the GIS layers' frames (securezone.exports), with their outer masks
            from .exports import frame_indices

            keep = sorted(set(keep) | set(frame_indices(nsamp + 1, grid.ny * grid.nx, max_bytes=1e8 / passes)
                                          .tolist()))
        t0_obs = time.perf_counter()
        pos_list = [positions[k][reported[k]] for k in range(nsamp + 1)]
        err_list = None if errors is None else [errs(k) for k in range(nsamp + 1)]
        if sc.smoother:
            res = run_smoother(wr, settings, times, pos_list, keep=keep,
                               progress=lambda stage, k, t, f: cb(stage)(k, t, f), errors=err_list)
            fwd, bwd = res.forward, res.backward
            smoothed = res.smoothed_area
        else:
            fwd = run_pass(wr, settings, times, pos_list, keep=keep, store_possible=True,
                           progress=cb("forward"), errors=err_list)
            bwd, smoothed = None, None
        observer_s = time.perf_counter() - t0_obs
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
    far = _far_outside(world.geometry, positions.reshape(-1, 2), grid.h, onland)
    frac = area / world_area
    t95 = _first_time(times, frac, 0.95)
    k_eff = int(np.searchsorted(times, t95)) if t95 is not None else len(times) - 1
    sweep_rate = 2.0 * n * sc.range_m * v_max  # m²/s, the fleet's sweep limit
    empty = None
    if fwd.possible is not None:
        none_left = ~fwd.possible.reshape(len(times), -1).any(axis=1)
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
        "time_to_80_percent_s": _first_time(times, area / world_area, 0.8),
        "time_to_80_percent_smoothed_s": (None if smoothed is None
                                          else _first_time(times, smoothed / world_area, 0.8)),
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
        "possible_sets_bytes": int(passes * fwd.possible.nbytes),
        "robots_on_land_fraction": float(far.mean()),
        "robots_on_land_note": "robot positions more than one cell (cell_m) outside O",
        "robots_outside_sea_fraction": float(onland.mean()),
        "robot_distance_outside_max_m": float(_outside_distance(world.geometry, positions.reshape(-1, 2),
                                                                onland).max(initial=0.0)),
        "max_tracking_error_m": track_err,
        "tracking_warning": warn,
        "strategy": strategy.info(),
        "arithmetic": arith,
        "fleet_s": fleet_s,
        "observer_s": observer_s,
    }
    from .exports import summary_common

    shared = summary_common(
        times=times, secure_area_m2=area, secure_area_outer_m2=fwd.secure_area_outer,
        world_area_m2=world_area,
        cell_m=grid.h, grid_shape=grid.shape, range_m=sc.range_m, intruder_speed_mps=sc.intruder_speed_mps,
        position_error_m=sc.position_error_m, open_boundary=sc.open_boundary, epoch0=None,
    )
    summary.update({k: v for k, v in shared.items() if k not in summary})  # one schema with observe
    summary["command"] = "run"
    from .failures import area_lost, describe

    summary["failures"] = describe(sc.failures, t_last)
    summary["area_lost_km2"] = area_lost(times, area, sc.failures) / 1e6
    summary["recovered"] = bool(area[-1] / world_area >= 0.95)
    result = MissionResult(scenario=sc, summary=summary, times=times, positions=positions, out=out,
                           world=world, raster=wr, strategy=strategy, forward=fwd, backward=bwd,
                           reported=reported)
    if outputs:
        _write_outputs(result, world, wr, grid, strategy, fwd, bwd)
    summary["elapsed_s"] = time.perf_counter() - t_start
    if outputs:
        from .io import write_json

        write_json(out / "summary.json", summary)
    return result


def _write_outputs(result: MissionResult, world, wr, grid, strategy, fwd, bwd) -> None:
    from .grid import mask_to_geometry
    from .io import write_geojson, write_json, write_secure_zone, write_tracks
    from .runstore import save_run
    from .viz import mission as vm

    sc = result.scenario
    out = result.out
    out.mkdir(parents=True, exist_ok=True)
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
    save_run(out, world=world, grid=grid, range=sc.range_m, intruder_speed=sc.intruder_speed_mps,
             position_error=sc.position_error_m, times=times, pos_t=tt[order],
             pos_x=px_rep[order], pos_y=py_rep[order],
             pos_robot=robot[order], possible=fwd.possible,
             possible_backward=None if bwd is None else bwd.possible,
             extra={"command": "run", "scenario": sc.name, "open_boundary": sc.open_boundary,
                    "occlusion": bool(result.summary["occlusion"])})
    write_json(out / "scenario.json", json.loads(sc.model_dump_json()))
    # pictures
    masks = result.masks
    summ = result.summary
    mid = (K - 1) // 2
    panels = []
    for k, outer in ((mid, fwd.kept.get(mid, (None, None))[1]), (K - 1, fwd.outer)):
        causal, anti = masks(k)
        panels.append(vm.Panel(t=float(times[k]), secure=causal, outer=outer, anticausal=anti,
                               positions=positions[k], curve=strategy.curve(float(times[k])),
                               fraction=float(wr.area_of(causal) / wr.area)))
    vm.save_mission_map(out / "map.png", world, wr, panels, title=_title(sc, summ), dpi=sc.outputs.map_dpi,
                        open_boundary=sc.open_boundary)
    vm.save_area_plot(out / "area.png", times, summ["secure_area_km2"], summ["secure_area_outer_km2"],
                      summ["secure_area_smoothed_km2"], summ["world_area_km2"], title=_title(sc, summ))
    if sc.outputs.animation:
        path = vm.save_mission_animation(out / "animation.gif", world, wr, times, positions, masks,
                                         curve=strategy.curve, frames=sc.outputs.animation_frames,
                                         fps=sc.outputs.animation_fps, open_boundary=sc.open_boundary,
                                         title=sc.name)
        summ["animation"] = path.name
    ks = sorted({int(round(f * (K - 1))) for f in (0.1, 0.35, 0.6, 0.85)})
    vm.save_frame_strip(out / "frames.png", world, wr, times, positions, masks, ks, curve=strategy.curve,
                        open_boundary=sc.open_boundary, title=sc.name)
    # GIS layers and report.html (causal secure zone, forward pass), as for observe
    from .exports import frames_from_pass, write_zone_outputs

    frames = frames_from_pass(fwd, wr, sorted(fwd.kept), None)
    params = {k: summ.get(k) for k in ("scenario", "world", "robots", "range_m", "robot_speed_mps",
                                       "intruder_speed_mps", "cell_m", "dt_s", "open_boundary")}
    summ["gis_outputs"] = write_zone_outputs(
        out, world=world, world_raster=wr, frames=frames, fix_t=tt, fix_robot=robot,
        fix_x=px_rep, fix_y=py_rep, detection_range_m=sc.range_m,
        summary=summ, params=params, title=_title(sc, summ), positions_at=lambda k: positions[k],
        crs_wkt=frame.crs.to_wkt() if frame.crs is not None else None,
    )


def _outside_distance(geom, pts: Array, outside: Array) -> Array:
    """Distance (m) from each point flagged ``outside`` to O (0 for the others)."""
    import shapely

    d = np.zeros(len(pts))
    if outside.any():
        d[outside] = shapely.distance(geom, shapely.points(pts[outside]))
    return d


def _far_outside(geom, pts: Array, h: float, outside: Array) -> Array:
    """Whether each point is more than one cell ``h`` outside O."""
    return _outside_distance(geom, pts, outside) > h


def _first_time(times: Array, frac: Array, level: float) -> float | None:
    k = np.flatnonzero(np.asarray(frac) >= level)
    return float(times[k[0]]) if len(k) else None


def _title(sc: Scenario, summ: dict) -> str:
    return (f"{sc.name}: {summ['robots']} robots, d = {sc.range_m / 1e3:g} km, "
            f"V ≤ {sc.robot.speed_max_mps:g} m/s, v̄ = {sc.intruder_speed_mps:g} m/s, "
            f"cells {sc.cell_m / 1e3:g} km")
