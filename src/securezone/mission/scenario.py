"""Scenario files: the schema of a mission and its line-aware YAML/TOML loaders.

YAML or TOML, validated by :class:`Scenario` (pydantic, frozen, unknown keys refused).
An error names the file, the key and the line (:func:`load_scenario`). Built-in
scenarios live in ``securezone/data/scenarios/*.yaml`` (:func:`builtin_scenarios`);
``biscay`` is the default mission.
"""

import importlib.resources
import re
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator

from ..errors import InputError
from ..fleet.failures import Failure
from ..units import parse_duration

__all__ = ["Gains", "OutputSpec", "RobotSpec", "Scenario", "StrategySpec", "WEEK_S",
           "builtin_scenarios", "load_scenario", "resolve_scenario"]

Array = np.ndarray


#: One week: the longest mission the built-in scenarios simulate.
WEEK_S = 7 * 86400.0

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Gains(_Strict):
    """Gains of equation (1): ``u = A^-1 (kp (w - y) + kd (w' - y') + w'')``."""

    kp: float = Field(0.01, gt=0, description="position gain (1/s²)")
    kd: float = Field(0.2, gt=0, description="velocity gain (1/s)")
    heading_gain: float | None = Field(
        0.05, gt=0,
        description="largest turn rate per radian of heading error (rad/s per rad); null: "
                    "equation (1) as it is (a slow robot may then circle: "
                    "securezone.fleet.control.tracking.TrackingGains)")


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
    occlusion_union
        With line of sight, also clear what several robots see together in vector
        geometry (an islet, a breakwater or a thin cape seen from several sides;
        :func:`securezone.observer.visibility.union_raise`). Off by default: on the
        built-in missions it changes no result measurably and costs up to twice the
        observer's time (archipelagos).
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
        Robots that stop, go silent or drift (:class:`securezone.fleet.failures.Failure`).
    """

    name: str = "mission"
    description: str = ""
    world: str = "biscay"
    open_boundary: bool = False
    occlusion: bool = True
    occlusion_union: bool = False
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
    #: injected faults (:mod:`securezone.fleet.failures`): stop, silent, drift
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
        hg = robot.gains.heading_gain if robot is not None else None
        if hg is not None and v * hg > 1.0 + 1e-9:
            raise ValueError(
                f"{v:g} s sub-steps with robot.gains.heading_gain = {hg:g} rad/s per rad: the "
                f"heading loop is unstable above 1 (here {v * hg:.2g}); use sub-steps of at most "
                f"{1.0 / hg:g} s or a smaller heading_gain"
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
        """The world as :func:`securezone.world.sea.load_world` takes it."""
        from ..world.sea import BUILTIN_WORLDS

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
    from ..fleet.strategies import StrategyParamError, make_strategy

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


