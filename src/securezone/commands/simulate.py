"""``securezone simulate``: run a fleet scenario of the paper's section 2 and draw it."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError

__all__ = ["register", "simulate_command", "write_trajectories"]


def write_trajectories(sim, path: str | Path) -> None:
    """Write ``t,robot,x,y,heading,speed`` rows (by time, then robot) atomically.

    Headings are wrapped to ``(-π, π]``. Circle and ellipse: robot ``i`` tracks setpoint
    ``i``; convoy: robot 0 is the leader, robot ``i`` the ``i``-th follower.
    """
    from ..fleet.dynamics import wrap_angle
    from ..io import atomic_path

    T, n = sim.states.shape[:2]
    table = np.empty((T * n, 6))
    table[:, 0] = np.repeat(sim.times, n)
    table[:, 1] = np.tile(np.arange(n), T)
    table[:, 2:4] = sim.positions.reshape(-1, 2)
    table[:, 4] = wrap_angle(sim.headings).ravel()
    table[:, 5] = sim.speeds.ravel()
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as f:
            f.write("t,robot,x,y,heading,speed\n")
            np.savetxt(f, table, fmt=["%.4f", "%d", "%.6f", "%.6f", "%.6f", "%.6f"],
                       delimiter=",")


def _check(name: str, value: float, *, positive: bool = True, integer: bool = False) -> None:
    if value is None:
        return
    if not math.isfinite(value) or (positive and value <= 0):
        raise InputError(f"--{name} must be a positive finite number, got {value!r}")
    if integer and value != int(value):
        raise InputError(f"--{name} must be a whole number, got {value!r}")


def simulate_command(
    scenario: str,
    out: Path,
    robots: int | None = None,
    duration: float | None = None,
    dt: float = 0.05,
    seed: int = 0,
    progress: bool | None = None,
) -> dict[str, Path]:
    """Run ``scenario`` and write trajectories.csv, snapshots.png and the animation in ``out``.

    Raises
    ------
    InputError
        On a bad argument (unknown scenario, non-positive sizes, too many samples).
    """
    from ..fleet.simulate import SCENARIOS, run_scenario

    if scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {scenario!r}: choose one of {', '.join(SCENARIOS)}")
    if robots is not None:
        if scenario == "convoy":
            if robots < 0:
                raise InputError("--robots (followers of the convoy) must be >= 0")
        elif robots < 1:
            raise InputError(f"--robots must be >= 1, got {robots}")
        if robots > 10_000:
            raise InputError(f"--robots {robots} is too many for pictures: use at most 10000")
    _check("duration", duration)
    _check("dt", dt)
    T = SCENARIOS[scenario]["duration"] if duration is None else duration
    if dt > T:
        raise InputError(f"--dt {dt} is longer than --duration {T}: take a smaller step")
    n = (SCENARIOS[scenario]["robots"] if robots is None else robots) + (scenario == "convoy")
    samples = int(round(T / dt)) + 1
    if samples * n > 20_000_000:
        raise InputError(
            f"{samples} samples x {n} robots is too large a table: raise --dt or lower --duration"
        )
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder", str(out))

    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    callback = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=samples - 1, desc=f"simulate {scenario}", unit="step", leave=False)

        def callback(j: int, total: int) -> None:
            bar.update(j - bar.n)

    from ..io import check_output_folder

    check_output_folder(out)
    t0 = time.perf_counter()
    try:
        sim = run_scenario(scenario, robots, T, dt, seed, callback=callback)
    finally:
        if bar is not None:
            bar.close()
    from ..viz.fleet import save_animation, save_snapshots

    out.mkdir(parents=True, exist_ok=True)
    files = {"trajectories": out / "trajectories.csv", "snapshots": out / "snapshots.png"}
    write_trajectories(sim, files["trajectories"])
    save_snapshots(sim, files["snapshots"])
    files["animation"] = save_animation(sim, out / "animation.gif", frames=min(100, samples))
    elapsed = time.perf_counter() - t0
    typer.echo(
        f"{scenario}: {sim.states.shape[1]} robots, {sim.times[-1]:g} s in {elapsed:.1f} s -> "
        + ", ".join(str(p) for p in files.values())
    )
    return files


def register(app: typer.Typer) -> None:
    """Add ``securezone simulate`` to the CLI."""

    @app.command("simulate")
    def simulate(
        scenario: str = typer.Argument(
            ..., metavar="{flocking,circle,ellipse,convoy}",
            help="flocking (2.1), circle or ellipse (2.2), convoy (2.3).",
        ),
        out: Path = typer.Option(..., "--out", help="Output folder."),  # noqa: B008
        robots: int | None = typer.Option(
            None, "--robots", help="Robots (default 20); for the convoy, followers (default 6)."
        ),
        duration: float | None = typer.Option(
            None, "--duration", help="Simulated seconds (default: flocking 100, circle and "
            "ellipse 62.8 = one turn, convoy 100)."
        ),
        dt: float = typer.Option(
            0.05, "--dt", help="Sample step (s) of the CSV; RK4 sub-steps of <= 0.01 s."
        ),
        seed: int = typer.Option(0, "--seed", help="Seed of the random initial states."),
    ) -> None:
        """Simulate a fleet of the paper's section 2 (flocking, circle, ellipse, convoy).

        Writes trajectories.csv, snapshots.png and an animation (GIF, or MP4 with
        ffmpeg) in --out.
        """
        simulate_command(scenario, out, robots, duration, dt, seed)
