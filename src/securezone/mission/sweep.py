"""Fleet sizing studies: many missions over a grid of scenario values (``securezone sweep``).

The planner's question is "how many robots, with what range, to prove ``target`` of the
sea secure within ``within``?". Each answer point is a whole mission (paper section 4:
strategy, equation (1) tracking, the guaranteed observer of equation (2)), so a study is
hundreds of independent missions: an embarrassingly parallel job, run here on
dask.distributed (a ``LocalCluster`` of single-threaded processes by default, the
kernels being numba; any scheduler address otherwise).

The pieces, each usable on its own:

- :func:`parse_vary`, :func:`load_study`: the axes (``--vary key=40:120:10``, or a
  ``sweep:`` block in a YAML scenario file, with product and zipped axes), checked
  against the :class:`securezone.mission.scenario.Scenario` schema before any case runs.
- :func:`plan_cases`: the cartesian product, one :class:`Case` per point, keyed by a
  hash of the resolved scenario (so a rerun finds what is done).
- :func:`run_case`: one mission, a pure function of its scenario (no shared state, no
  file written unless asked to), that never raises for a failing mission.
- :func:`run_sweep`: run the missing cases (serially or on Dask), record each as it
  finishes under ``DIR/cases/<id>/``, and write ``DIR/sweep.parquet``, ``DIR/sweep.csv``,
  ``DIR/sweep.json`` and ``DIR/sweep.png``.
- :func:`smallest_meeting`: the answer, the smallest value of the first axis (the
  fleet) that reaches ``target`` within ``within``, per value of the other axes.

Dask and pyarrow are the optional extra ``securezone[sweep]``.

Why one module of over 600 lines: the study (axes, zipped and product keys, line-aware
errors of the ``sweep:`` block), the resumable case records and the Dask driver share
the case-id and record formats; pictures are in :mod:`securezone.viz.sweep`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import socket
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..errors import InputError
from ..progress import Progress
from ..units import first_time, parse_duration, target_column
from .overrides import check_key, scalar, set_key
from .scenario import Scenario

__all__ = [
    "FIGURES",
    "Axis",
    "Case",
    "Study",
    "SweepResult",
    "parse_values",
    "parse_vary",
    "load_study",
    "plan_cases",
    "case_id",
    "run_case",
    "run_case_on_worker",
    "case_figures",
    "run_sweep",
    "smallest_meeting",
]

#: The summary figures of a case, under their ``summary.json`` names (NaN when missing).
FIGURES = (
    "secured_fraction_final",
    "time_to_95_percent_s",
    "sweep_efficiency",
    "robots_on_land_fraction",
    "elapsed_s",
)


#: Environment of the local cluster's worker processes (one thread each). Not
#: ``NUMBA_NUM_THREADS``: a spawned worker imports numba (through the parent's main
#: module) before the nanny sets its environment, so numba's threads start at the core
#: count, and once they run a different ``NUMBA_NUM_THREADS`` makes every later compile
#: fail ("Cannot set NUMBA_NUM_THREADS to a different value once the threads have been
#: launched"): each case on a worker sets its own thread count instead (:func:`run_case_on_worker`).
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}

#: numba threads of a case on a Dask worker: the cores are shared between the cases
CASE_THREADS = 1


# ---------------------------------------------------------------- axes
@dataclass(frozen=True)
class Axis:
    """One axis of the product: one key, or several keys varied together (zipped).

    Attributes
    ----------
    keys
        Dotted scenario keys (``robots``, ``robot.speed_max_mps``, ``strategy.lookahead``).
    rows
        One tuple of values (one per key) per point of the axis.
    origin
        Where the axis was given (``--vary``, or ``file:line``), for error messages.
    """

    keys: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    origin: str = "--vary"


def parse_values(text: Any, key: str, where: str | None = None) -> list[Any]:
    """The values of one key: ``start:stop:step`` (stop included), ``start:stop`` (step 1),
    ``a,b,c``, or a YAML list.

    Raises
    ------
    InputError
        Naming ``where`` (default ``--vary KEY``): a malformed or empty range.
    """
    where = where or f"--vary {key}"
    if isinstance(text, list | tuple):
        vals = [scalar(v) if isinstance(v, str) else v for v in text]
    elif isinstance(text, str) and ":" in text and not any(c.isalpha() for c in text):
        parts = [scalar(p) for p in text.split(":")]
        if len(parts) not in (2, 3) or not all(isinstance(p, int | float) and not isinstance(p, bool)
                                               for p in parts):
            raise InputError(f"{where}={text!r}: a range is START:STOP[:STEP] with numbers, "
                             "e.g. robots=40:120:10")
        start, stop = parts[0], parts[1]
        step = parts[2] if len(parts) == 3 else 1
        if not step > 0 or not all(math.isfinite(p) for p in parts):
            raise InputError(f"{where}={text!r}: the step must be a positive number")
        count = int(math.floor((stop - start) / step + 1e-9)) + 1
        if all(isinstance(p, int) for p in parts):
            vals = [start + i * step for i in range(count)]
        else:  # rounded so that 0.1 steps give 0.3, not 0.30000000000000004
            vals = [float(round(start + i * step, 12)) for i in range(count)]
    elif isinstance(text, str):
        vals = [scalar(p) for p in text.split(",") if p.strip() != ""]
    else:
        vals = [text]
    if not vals:
        raise InputError(f"{where}={text!r}: empty range: no value to run (START:STOP:STEP needs "
                         "STOP >= START)")
    return vals


def parse_vary(spec: str) -> Axis:
    """``key=values`` (a ``--vary`` option) as a one-key :class:`Axis`."""
    key, sep, values = spec.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(f"--vary {spec!r}: expected KEY=VALUES, e.g. robots=40:120:10 or "
                         "range_m=4000,6000")
    return Axis((key,), tuple((v,) for v in parse_values(values, key)), "--vary")


def zip_axis(specs: Sequence[str]) -> Axis:
    """Several ``key=values`` varied together (the ``--zip`` options), all of one length."""
    axes = [parse_vary(s) for s in specs]
    n = {len(a.rows) for a in axes}
    if len(n) > 1:
        lens = ", ".join(f"{a.keys[0]}: {len(a.rows)}" for a in axes)
        raise InputError(f"--zip: the zipped keys need as many values each ({lens})")
    rows = tuple(tuple(a.rows[i][0] for a in axes) for i in range(len(axes[0].rows)))
    return Axis(tuple(a.keys[0] for a in axes), rows, "--zip")


# ---------------------------------------------------------------- the study
def _raw_block(text: str) -> Any:
    """The ``sweep:`` block with its plain scalars read by :func:`_scalar`, not by YAML 1.1
    (which reads ``40:120:10`` as the sexagesimal number 146,410)."""
    root = yaml.compose(text, Loader=yaml.SafeLoader)

    def conv(node):
        if isinstance(node, yaml.MappingNode):
            return {k.value: conv(v) for k, v in node.value}
        if isinstance(node, yaml.SequenceNode):
            return [conv(v) for v in node.value]
        if node.style is None:  # plain: ours to read; quoted: a string
            return node.value if ":" in node.value else scalar(node.value)
        return node.value

    for k, v in root.value:
        if k.value == "sweep":
            return conv(v)
    return None


#: The keys of a ``sweep:`` block (see :func:`load_study`).
_BLOCK_KEYS = ("product", "zip", "repeat", "seed", "target", "within")


@dataclass(frozen=True)
class Study:
    """A base scenario, its axes and the planner's question.

    Attributes
    ----------
    base
        The scenario every case starts from.
    axes
        The product's axes, in order (the first is the x axis of the plot and the one
        :func:`smallest_meeting` minimizes, normally ``robots``).
    repeat, seed
        Cases per point and the first seed (only for scenarios with a ``seed`` key).
    target, within_s
        The question: ``target`` of the sea proven secure within ``within_s`` seconds.
    source
        The scenario's name or file.
    """

    base: Scenario
    axes: tuple[Axis, ...]
    repeat: int = 1
    seed: int = 0
    target: float | None = None
    within_s: float | None = None
    source: str = ""

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(k for a in self.axes for k in a.keys)


def load_study(
    scenario: str | Path | None,
    vary: Sequence[str] = (),
    zipped: Sequence[str] = (),
    *,
    repeat: int | None = None,
    seed: int | None = None,
    target: float | None = None,
    within: str | float | None = None,
) -> Study:
    """The study from a scenario (built-in name or file, maybe with a ``sweep:`` block)
    and the command line's ``--vary`` / ``--zip`` axes (added after the file's).

    A ``sweep:`` block (YAML files)::

        sweep:
          product:                 # one axis per key, in this order
            robots: 40:120:10
            range_m: [4000, 6000, 8000]
          zip:                     # varied together: one axis (a list of such maps: several)
            intruder_speed_mps: [1.0, 1.5]
            dt_s: [600, 300]
          target: 0.95
          within: 2 d

    Raises
    ------
    InputError
        Naming the key (and the file and line for a ``sweep:`` block): unknown keys,
        values of the wrong type, empty ranges, keys given twice, no axis at all.

    Long because every key of a ``sweep:`` block is checked with its own line-aware
    error before any case runs.
    """
    from .scenario import _validate, _yaml_lines, builtin_scenarios, resolve_scenario

    spec = "biscay" if scenario is None else str(scenario)
    p = Path(spec)
    block: dict | None = None
    lines: dict[tuple, int] = {}
    if spec not in builtin_scenarios() and p.suffix.lower() in (".yaml", ".yml") and p.is_file():
        text = p.read_text()
        lines = _yaml_lines(text, spec)
        data = yaml.safe_load(text)
        if isinstance(data, dict) and "sweep" in data:
            data = dict(data)
            data.pop("sweep")
            block = _raw_block(text)
        base = _validate(data, spec, lines.get, str(p.resolve().parent))
    else:
        base = resolve_scenario(scenario)
    axes: list[Axis] = []
    opts: dict[str, Any] = {}
    if block is not None:
        def where(*loc) -> str:
            line = lines.get(("sweep",) + loc) or lines.get(("sweep",))
            return f"{spec}:{line}: sweep.{'.'.join(map(str, loc))}" if loc else f"{spec}:{line}: sweep"

        if not isinstance(block, dict):
            raise InputError(f"{where()}: expected a mapping with product, zip, target, within")
        for k in block:
            if k not in _BLOCK_KEYS:
                known = ", ".join(_BLOCK_KEYS)
                raise InputError(f"{where(k)}: unknown key {k!r} (known: {known})")
        for k, v in (block.get("product") or {}).items():
            vals = parse_values(v, k, where("product", k))
            axes.append(Axis((k,), tuple((x,) for x in vals), where("product", k)))
        groups = block.get("zip") or []
        groups = [groups] if isinstance(groups, dict) else groups
        for gi, g in enumerate(groups):
            loc = ("zip", gi) if isinstance(block.get("zip"), list) else ("zip",)
            if not isinstance(g, dict) or not g:
                raise InputError(f"{where(*loc)}: expected a mapping of keys to lists of values")
            cols = {k: parse_values(v, k, where(*loc, k)) for k, v in g.items()}
            n = {len(c) for c in cols.values()}
            if len(n) > 1:
                lens = ", ".join(f"{k}: {len(c)}" for k, c in cols.items())
                raise InputError(f"{where(*loc)}: the zipped keys need as many values each ({lens})")
            rows = tuple(zip(*cols.values(), strict=True))
            axes.append(Axis(tuple(cols), rows, where(*loc)))
        for k in ("repeat", "seed", "target", "within"):
            if k in block:
                opts[k] = block[k]
                opts[k + "_where"] = where(k)
    if vary:
        axes.extend(parse_vary(s) for s in vary)
    if zipped:
        axes.append(zip_axis(zipped))
    if not axes:
        raise InputError("nothing to vary: give --vary KEY=VALUES (e.g. robots=40:120:10) or a sweep: "
                         "block in the scenario file")
    seen: dict[str, str] = {}
    for a in axes:
        for k in a.keys:
            check_key(k, f"{a.origin} {k}" if a.origin in ("--vary", "--zip") else a.origin)
            if k in seen:
                raise InputError(f"{a.origin}: key {k!r} is varied twice (also by {seen[k]})")
            seen[k] = a.origin

    def pick(name, cli, conv, default):
        if cli is not None:
            return conv(cli, f"--{name}")
        if name in opts:
            return conv(opts[name], opts[name + "_where"])
        return default

    def as_int(v, w, lo):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise InputError(f"{w}: expected a whole number >= {lo}, got {v!r}")
        return v

    def as_target(v, w):
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v <= 1:
            raise InputError(f"{w}: expected a fraction of the sea in (0, 1], e.g. 0.95, got {v!r}")
        return float(v)

    def as_within(v, w):
        try:
            d = parse_duration(v)
        except ValueError as e:
            raise InputError(f"{w}: {e}") from None
        if not d > 0:
            raise InputError(f"{w}: expected a positive duration, e.g. 2d")
        return d

    rep = pick("repeat", repeat, lambda v, w: as_int(v, w, 1), 1)
    sd = pick("seed", seed, lambda v, w: as_int(v, w, 0), 0)
    tg = pick("target", target, as_target, None)
    wi = pick("within", within, as_within, None)
    if (tg is None) != (wi is None):
        raise InputError("--target and --within go together (e.g. --target 0.95 --within 2d)")
    if rep > 1 and "seed" not in Scenario.model_fields:
        raise InputError(f"--repeat {rep}: the scenario has no random element (no seed key), so the "
                         "repeats would be the same mission; use --repeat 1")
    return Study(base=base, axes=tuple(axes), repeat=rep, seed=sd, target=tg, within_s=wi, source=spec)


# ---------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One mission of the study.

    Attributes
    ----------
    id
        :func:`case_id` of the scenario (16 hex digits).
    values
        The varied keys and their values, in axis order.
    scenario
        The resolved scenario.
    seed
        The repeat's seed (``None`` without repeats).
    """

    id: str
    values: dict[str, Any]
    scenario: Scenario
    seed: int | None = None


def case_id(scenario: Scenario, seed: int | None = None) -> str:
    """A hash of the resolved scenario (every key but the description, the world as the
    path it loads), the seed and the securezone version: equal missions, equal ids."""
    from .. import __version__

    data = scenario.model_dump(mode="json", exclude={"description"})
    data["world"] = scenario.world_spec()
    blob = json.dumps({"scenario": data, "seed": seed, "version": __version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def plan_cases(study: Study) -> list[Case]:
    """The cartesian product of the axes (times the repeats), each case validated.

    Animations are switched off (``outputs.animation: false``): a case keeps light.

    Raises
    ------
    InputError
        The first value that the scenario refuses, naming its key and where it was given.
    """
    from itertools import product

    from .scenario import _validate

    base = study.base.model_dump(mode="python")
    base_dir = study.base.base_dir
    seeds: list[int | None] = [None] if study.repeat == 1 else [study.seed + i for i in range(study.repeat)]
    cases: list[Case] = []
    for combo in product(*(range(len(a.rows)) for a in study.axes)):
        values: dict[str, Any] = {}
        data = json.loads(json.dumps(base, default=str))
        for a, i in zip(study.axes, combo, strict=True):
            for k, v in zip(a.keys, a.rows[i], strict=True):
                values[k] = v
                set_key(data, k, v)
        set_key(data, "outputs.animation", False)
        for s in seeds:
            if s is not None:
                data["seed"] = s
            try:
                sc = _validate(data, study.source or "scenario", lambda loc: None, base_dir)
            except InputError as e:
                # name the axis value at fault: the first key whose value alone fails
                culprit = _culprit(study, values, base, base_dir)
                raise InputError(f"{culprit}: {str(e).split(': ', 1)[-1]}") from None
            cases.append(Case(case_id(sc, s), dict(values), sc, s))
    return cases


def _culprit(study: Study, values: dict, base: dict, base_dir) -> str:
    from .scenario import _validate

    for a in study.axes:
        for k in a.keys:
            data = json.loads(json.dumps(base, default=str))
            set_key(data, k, values[k])
            try:
                _validate(data, "scenario", lambda loc: None, base_dir)
            except InputError:
                where = f"{a.origin} {k}" if a.origin in ("--vary", "--zip") else a.origin
                return f"{where}={values[k]!r}"
    return "the combination " + ", ".join(f"{k}={v!r}" for k, v in values.items())


# ---------------------------------------------------------------- one case
def run_case_on_worker(scenario: Scenario, out: str | Path | None = None) -> dict[str, Any]:
    """:func:`run_case` with numba's parallel kernels on :data:`CASE_THREADS` threads
    (``numba.set_num_threads``, per calling thread: the worker's task thread keeps it), so
    that the cases of a worker process do not oversubscribe the cores."""
    use_case_threads()
    return run_case(scenario, out)


def use_case_threads() -> None:
    """Run numba's parallel kernels of this thread on :data:`CASE_THREADS` threads."""
    import numba

    numba.set_num_threads(min(CASE_THREADS, numba.config.NUMBA_NUM_THREADS))


def run_case(scenario: Scenario, out: str | Path | None = None) -> dict[str, Any]:
    """Run one mission, a pure function of its scenario: it never raises for a failing
    mission (the error is returned), and writes files only when ``out`` is given.

    Parameters
    ----------
    scenario
        The mission (:class:`securezone.mission.scenario.Scenario`).
    out
        Write the mission's own outputs there (``run_mission``'s files; the folder must
        be reachable from the worker). ``None``: compute only.

    Returns
    -------
    dict
        ``summary`` (the mission's ``summary.json`` content, ``None`` on failure),
        ``error`` (``"Type: message"`` or ``None``), ``elapsed_s`` (the whole case),
        ``host`` and ``pid`` of the process that ran it.
    """
    from .runner import run_mission

    t0 = time.perf_counter()
    summary, error = None, None
    try:
        res = run_mission(scenario, out if out is not None else os.devnull, progress=False,
                          outputs=out is not None)
        summary = json.loads(json.dumps(res.summary, default=float))
    except Exception as e:  # a failing case is a result, not the end of the sweep
        error = f"{type(e).__name__}: {e}".splitlines()[0]
    return {"summary": summary, "error": error, "elapsed_s": time.perf_counter() - t0,
            "host": socket.gethostname(), "pid": os.getpid()}


def case_figures(summary: Mapping[str, Any] | None, target: float | None = None) -> dict[str, float]:
    """The row figures of a case from its summary: the :data:`FIGURES` it has (NaN for
    those it lacks, or never reached), ``time_to_95_percent_s`` and the target's time from
    the causal area curve when the summary does not give them."""
    out = {k: math.nan for k in FIGURES}
    if target is not None:
        out[target_column(target)] = math.nan
    if summary is None:
        return out
    for k in FIGURES:
        v = summary.get(k)
        if isinstance(v, int | float) and not isinstance(v, bool):
            out[k] = float(v)
    curve = None
    if summary.get("times_s") and summary.get("secure_area_km2") and summary.get("world_area_km2"):
        area = np.asarray(summary["secure_area_km2"], float)
        curve = (summary["times_s"], area / summary["world_area_km2"])
    levels = {"time_to_95_percent_s": 0.95}
    if target is not None:
        levels[target_column(target)] = target
    for col, level in levels.items():
        if col in summary:  # the mission's own figure (None: never reached)
            out[col] = math.nan if summary[col] is None else float(summary[col])
        elif curve is not None:
            t = first_time(curve[0], curve[1], level, tol=1e-12)
            out[col] = math.nan if t is None else t
    return out


# ---------------------------------------------------------------- the sweep
@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    rows
        One dict per case (plan order): ``case_id``, the varied keys, (``seed``), the
        figures, ``error``.
    ran, skipped
        Case ids computed in this run, and found finished in ``DIR/cases``.
    wall_s
        Wall time of the run (cluster start included).
    answer
        :func:`smallest_meeting` when the study has a target.
    dashboard
        The Dask dashboard address, when there was one.
    """

    rows: list[dict[str, Any]]
    ran: list[str]
    skipped: list[str]
    wall_s: float
    answer: list[dict[str, Any]] | None = None
    dashboard: str | None = None
    out: Path | None = None
    files: list[Path] = field(default_factory=list)


def _record_path(out: Path, cid: str) -> Path:
    return out / "cases" / cid / "case.json"


def _load_record(out: Path, cid: str) -> dict | None:
    p = _record_path(out, cid)
    if not p.is_file():
        return None
    try:
        rec = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return None  # a damaged record is recomputed
    return rec if rec.get("id") == cid else None


def _write_record(out: Path, case: Case, result: Mapping[str, Any]) -> dict:
    from ..io import write_json

    folder = out / "cases" / case.id
    if result.get("summary") is not None:
        write_json(folder / "summary.json", result["summary"])
    rec = {"id": case.id, "values": case.values, "seed": case.seed, "error": result.get("error"),
           "elapsed_s": result.get("elapsed_s"), "host": result.get("host"), "pid": result.get("pid"),
           "finished_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "scenario": json.loads(case.scenario.model_dump_json())}
    write_json(folder / "case.json", rec)  # written last: its presence marks the case finished
    return rec


def _row(study: Study, case: Case, rec: Mapping[str, Any] | None, out: Path) -> dict[str, Any]:
    row: dict[str, Any] = {"case_id": case.id, **case.values}
    if study.repeat > 1:
        row["seed"] = case.seed
    summary = None
    if rec is not None and rec.get("error") is None:
        p = out / "cases" / case.id / "summary.json"
        summary = json.loads(p.read_text()) if p.is_file() else None
    figs = case_figures(summary, study.target)
    if rec is not None and isinstance(rec.get("elapsed_s"), int | float) and math.isnan(figs["elapsed_s"]):
        figs["elapsed_s"] = float(rec["elapsed_s"])
    row.update(figs)
    row["error"] = None if rec is None else rec.get("error")
    if rec is None:
        row["error"] = "not finished (rerun the sweep to complete it)"
    return row


def smallest_meeting(study: Study, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The planner's answer: per combination of the other axes, the smallest value of the
    first axis whose cases (all repeats) prove ``target`` secure within ``within_s``.

    Returns
    -------
    list of dict
        ``{"group": {key: value}, "key": first key, "smallest": value or None,
        "time_s": its time to the target}``, in plan order.
    """
    if study.target is None or study.within_s is None:
        return []
    col = target_column(study.target)
    first = study.axes[0]
    others = [k for a in study.axes[1:] for k in a.keys]
    groups: dict[tuple, dict] = {}
    for r in rows:
        g = tuple((k, r[k]) for k in others)
        x = tuple(r[k] for k in first.keys)
        t = r.get(col)
        ok = r.get("error") is None and t is not None and not math.isnan(t) and t <= study.within_s + 1e-9
        e = groups.setdefault(g, {})
        prev = e.get(x)
        e[x] = (ok and (prev is None or prev[0]), max(t if ok else math.inf, prev[1] if prev else -math.inf))
    answer = []
    for g, pts in groups.items():
        best = None
        for x in sorted(pts, key=lambda v: tuple(_sortable(u) for u in v)):
            if pts[x][0]:
                best = x
                break
        val = None
        if best is not None:
            val = best[0] if len(best) == 1 else dict(zip(first.keys, best, strict=True))
        answer.append({"group": dict(g), "key": ",".join(first.keys), "smallest": val,
                       "time_s": None if best is None else pts[best][1]})
    return answer


def _sortable(v):
    return (0, v) if isinstance(v, int | float) else (1, str(v))


def format_answer(study: Study, answer: Sequence[Mapping[str, Any]]) -> list[str]:
    """One line per group: ``range_m=6000: robots=80 (95% after 1.98 d)``."""
    lines = []
    for a in answer:
        g = ", ".join(f"{k}={v}" for k, v in a["group"].items()) or "all"
        if a["smallest"] is None:
            lines.append(f"{g}: no {a['key']} in the sweep reaches it")
        else:
            lines.append(f"{g}: {a['key']}={a['smallest']} ({100 * study.target:g}% after "
                         f"{a['time_s'] / 86400:.2f} d)")
    return lines


def _write_tables(study: Study, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """``sweep.parquet`` (pyarrow; missing figures are nulls) and ``sweep.csv`` (empty)."""
    import csv

    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..io import atomic_path

    cols = list(rows[0]) if rows else ["case_id", *study.keys, *FIGURES, "error"]

    def clean(v):
        return None if isinstance(v, float) and math.isnan(v) else v

    fields = []
    for c in cols:
        vals = [clean(r.get(c)) for r in rows]
        kinds = {type(v) for v in vals if v is not None}
        if c in FIGURES or (c.startswith("time_to_") and c.endswith("_percent_s")):
            t = pa.float64()  # a figure, even when every case lacks it
        elif c == "error" or c == "case_id" or kinds <= {str}:
            t = pa.string()
        elif kinds <= {bool}:
            t = pa.bool_()
        elif kinds <= {int}:
            t = pa.int64()
        elif kinds <= {int, float}:
            t = pa.float64()
        else:
            t = pa.string()
        fields.append(pa.field(c, t))
    data = {}
    for f in fields:
        vals = [clean(r.get(f.name)) for r in rows]
        if pa.types.is_string(f.type):
            vals = [None if v is None else str(v) for v in vals]
        elif pa.types.is_floating(f.type):
            vals = [None if v is None else float(v) for v in vals]
        data[f.name] = pa.array(vals, type=f.type)
    table = pa.table(data, schema=pa.schema(fields))
    pq_path, csv_path = out / "sweep.parquet", out / "sweep.csv"
    with atomic_path(pq_path) as tmp:
        pq.write_table(table, tmp)
    with atomic_path(csv_path) as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for r in rows:
                w.writerow(["" if clean(r.get(c)) is None else
                            (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
    return [pq_path, csv_path]


def run_sweep(
    study: Study,
    out: str | Path,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    client: Any = None,
    case_outputs: bool = False,
    retry_failed: bool = False,
    progress: bool | None = None,
    on_event: Callable[[str], None] | None = None,
    picture: bool = True,
) -> SweepResult:
    """Run the study's missing cases and write the tables, the answer and the plot.

    Parameters
    ----------
    study
        :func:`load_study`.
    out
        The sweep folder: ``cases/<id>/`` (``case.json``, ``summary.json``), then
        ``sweep.parquet``, ``sweep.csv``, ``sweep.json``, ``sweep.png``.
    workers
        Processes of the local cluster (one thread each); ``0`` runs the cases one by
        one in this process, without Dask.
    scheduler
        Address of a running Dask scheduler (``tcp://host:8786``) instead of a local cluster.
    client
        A ``distributed.Client`` to use as it is (tests, notebooks); closes nothing.
    case_outputs
        Also write each mission's own files (``summary.json``, maps, run record; never an
        animation) from the worker into ``cases/<id>/mission/``: the folder must then be
        on a file system the workers share.
    retry_failed
        Recompute the cases recorded with an error (by default a rerun keeps them).
    progress
        A bar over the cases on stderr (default: when stderr is a terminal).
    on_event
        Called with one-line messages (the dashboard address, ...).
    picture
        Draw ``sweep.png``.

    Returns
    -------
    SweepResult

    Long because resuming, the local or remote cluster and the tables share the records of one run.
    """
    t0 = time.perf_counter()
    out = Path(out)
    say = on_event or (lambda msg: None)
    cases = plan_cases(study)
    todo, skipped = [], []
    records: dict[str, dict | None] = {}
    for c in cases:
        rec = _load_record(out, c.id)
        if rec is not None and not (retry_failed and rec.get("error")):
            records[c.id] = rec
            skipped.append(c.id)
        elif c.id not in {t.id for t in todo}:
            todo.append(c)
    by_id = {c.id: c for c in cases}
    ran: list[str] = []
    dashboard = None

    def mission_dir(c: Case) -> str | None:
        return str((out / "cases" / c.id / "mission").resolve()) if case_outputs else None

    def done(cid: str, result: Mapping[str, Any]) -> None:
        records[cid] = _write_record(out, by_id[cid], result)
        ran.append(cid)

    bar = Progress(len(cases), "sweep", progress, unit="case", initial=len(cases) - len(todo))
    completed = False
    try:
        if todo and workers == 0 and scheduler is None and client is None:
            for c in todo:
                done(c.id, run_case(c.scenario, mission_dir(c)))
                if bar is not None:
                    bar.update(1)
        elif todo:
            dashboard = _run_on_dask(todo, done, bar, say, workers=workers, scheduler=scheduler,
                                     client=client, mission_dir=mission_dir)
        completed = True
    finally:
        if bar is not None:
            bar.close()
        rows = [_row(study, c, records.get(c.id), out) for c in cases]
        # interrupted (Ctrl-C, a lost scheduler): the tables of what is done, if anything is
        files = _write_tables(study, rows, out) if completed or ran else []
    answer = smallest_meeting(study, rows) if study.target is not None else None
    wall = time.perf_counter() - t0
    res = SweepResult(rows=rows, ran=ran, skipped=skipped, wall_s=wall, answer=answer, dashboard=dashboard,
                      out=out, files=files)
    _write_meta(study, res, out, workers=workers, scheduler=scheduler)
    res.files.append(out / "sweep.json")
    if picture and rows:
        from ..viz.sweep import save_sweep_plot

        save_sweep_plot(out / "sweep.png", study, rows, answer)
        res.files.append(out / "sweep.png")
    return res


def local_cluster(workers: int):
    """A local Dask cluster of ``workers`` processes, one thread each (:data:`WORKER_ENV`;
    numba's threads are set by each case, :func:`run_case_on_worker`)."""
    from distributed import LocalCluster

    return LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                        dashboard_address=":0" if _has_bokeh() else None,
                        env=dict(WORKER_ENV), silence_logs=logging.ERROR)


def _run_on_dask(todo: list[Case], done, bar, say, *, workers: int, scheduler: str | None, client: Any,
                 mission_dir) -> str | None:
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - the extra is missing
        raise InputError("securezone sweep runs on Dask: pip install 'securezone[sweep]' (or use "
                         "--workers 0 to run the cases one by one here)") from None
    own_cluster = own_client = None
    try:
        if client is None:
            if scheduler is not None:
                try:
                    client = own_client = Client(scheduler, timeout="20s")
                except (OSError, TimeoutError) as e:
                    raise InputError(f"--scheduler {scheduler}: no Dask scheduler answers there "
                                     f"({e})") from None
            else:
                own_cluster = local_cluster(workers)
                client = own_client = Client(own_cluster)
        _check_workers(client)
        link = _dashboard(client)
        if link:
            say(f"dashboard: {link}")
        futures = {client.submit(run_case_on_worker, c.scenario, mission_dir(c),
                                 key=f"securezone-case-{c.id}", pure=False): c.id for c in todo}
        for fut in as_completed(list(futures)):
            cid = futures[fut]
            try:
                result = fut.result()
            except Exception as e:  # the worker died too often (KilledWorker), or a lost connection
                msg = f"case {cid}: {type(e).__name__}: {e}".splitlines()[0]
                say(msg + " (not recorded: a rerun retries it)")
                if bar is not None:
                    bar.update(1)
                continue
            done(cid, result)
            if bar is not None:
                bar.update(1)
        return link
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _dashboard(client: Any) -> str | None:
    try:
        link = client.dashboard_link
    except Exception:  # no dashboard (bokeh missing on the scheduler)
        return None
    return link or None


def _worker_info() -> dict[str, Any]:
    """What a worker runs: its securezone version, Python and numba threads."""
    import platform

    import numba

    from .. import __version__

    return {"securezone": __version__, "python": platform.python_version(),
            "numba_threads": numba.get_num_threads()}


def _check_workers(client: Any) -> None:
    """Refuse workers without securezone, or with another version (their results would
    not be the cases' ids)."""
    from .. import __version__

    try:
        infos = client.run(_worker_info)
    except Exception as e:
        raise InputError(f"the Dask workers cannot run securezone ({type(e).__name__}: {e}); install "
                         "securezone[sweep] on every worker") from None
    bad = {w: i["securezone"] for w, i in infos.items() if i.get("securezone") != __version__}
    if bad:
        w, v = next(iter(bad.items()))
        raise InputError(f"Dask worker {w} runs securezone {v}, this client {__version__}: install the same "
                         "version on every worker")


def _write_meta(study: Study, res: SweepResult, out: Path, *, workers: int, scheduler: str | None) -> None:
    from ..io import write_json

    def jsonable(v):
        if isinstance(v, float):
            return v if math.isfinite(v) else None
        if isinstance(v, Mapping):
            return {k: jsonable(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [jsonable(x) for x in v]
        return v

    meta = {
        "source": study.source,
        "axes": [{"keys": list(a.keys), "values": [list(r) for r in a.rows]} for a in study.axes],
        "repeat": study.repeat,
        "cases": len(res.rows),
        "ran": len(res.ran),
        "skipped": len(res.skipped),
        "failed": sum(1 for r in res.rows if r.get("error")),
        "wall_s": res.wall_s,
        "workers": None if scheduler else workers,
        "scheduler": scheduler,
        "target": study.target,
        "within_s": study.within_s,
        "answer": res.answer,
        "figures": list(FIGURES),
    }
    write_json(out / "sweep.json", jsonable(meta))


def iter_rows(path: str | Path) -> Iterable[dict[str, Any]]:
    """The rows of a ``sweep.parquet`` (for scripts that do not use pandas)."""
    import pyarrow.parquet as pq

    yield from pq.read_table(path).to_pylist()
