"""Running the observer over a whole record of positions (and the smoother).

The forward pass is eq. (2); the backward pass is the same observer run on reversed
time (section 4.2: ``X(t) ∩ (X(t+dt) - dt F)``), with the same guarantee rules. The
complete secure zone is the causal one united with the anticausal one: its possible
set is the intersection of the forward and backward possible sets.

The possible sets are stored one bit per cell and per sample (``np.packbits``), each
sample's plane compressed on its own (:class:`~securezone.observer.planes.PackedPlanes`):
packed, a run of K samples on N cells would keep ``K N / 8`` bytes a pass (0.44 GB for
the 720 samples of the Bay of Biscay at 250 m); compressed, the blocky possible sets
take a small fraction of that (docs/observer.md, "Memory of the smoother"). The
smoother combines the two passes sample by sample, so no uncompressed stack is ever
held.

The two passes do not read each other until they are combined, so on a machine with
two cores or more the backward pass runs in a process of its own while the forward pass
runs in the caller's (:class:`BackwardProcess`): each pass leaves a core mostly idle
(its serial kernels and its Python), and the two together take about the longer pass's
time (docs/observer.md, "The two passes side by side").
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time as _time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..world.grid import WorldRaster
from .bound import ObserverModel, ObserverSettings, init, possible_packed, secure_masks, step
from .planes import PackedPlanes


@dataclass
class PassResult:
    """One pass of the observer (forward or backward) over all samples.

    Attributes
    ----------
    times
        Sample times, in the order the pass visited them.
    secure_area, secure_area_outer
        Area (m²) of the inner and outer approximations of S at each sample.
    possible
        The packed bits of the cells that may hold an intruder (the complement of the
        inner approximation within O) at each sample, compressed plane by plane
        (``possible[k]`` is the ``(ny, ceil(nx / 8))`` array of ``np.packbits``), if stored.
    inner, outer
        Masks at the last sample of the pass.
    kept
        ``{index: (inner, outer)}`` masks at requested sample indices.
    """

    times: np.ndarray
    secure_area: np.ndarray
    secure_area_outer: np.ndarray
    possible: PackedPlanes | None
    inner: np.ndarray
    outer: np.ndarray
    kept: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    elapsed_s: float = 0.0


def run_pass(
    world: WorldRaster,
    settings: ObserverSettings,
    times: Sequence[float],
    positions: Sequence[np.ndarray],
    *,
    reverse: bool = False,
    keep: Sequence[int] = (),
    store_possible: bool = False,
    progress: Callable[[int, float, float], None] | None = None,
    errors: Sequence[np.ndarray | None] | None = None,
) -> PassResult:
    """Run the observer over every sample.

    Parameters
    ----------
    world
        The world on its grid.
    settings
        Observer settings.
    times, positions
        Sample times (increasing) and the ``(n_k, 2)`` positions seen at each.
    reverse
        Run backward in time (the anticausal pass of the smoother).
    keep
        Sample indices (in the original order) whose masks are returned.
    store_possible
        Keep the packed possible set of every sample (compressed plane by plane).
    progress
        Called as ``progress(k, t, secured_fraction)`` after each sample.
    errors
        Optional per-sample ``(n_k,)`` position-error bounds of the robots in
        ``positions`` (a drifting robot sees a disk of ``d - E_i``, :func:`observer.bound.step`).
    """
    t0 = _time.perf_counter()
    times = np.asarray(times, dtype=float)
    order = np.arange(len(times))[::-1] if reverse else np.arange(len(times))
    model = ObserverModel.build(world, settings)
    rec = PassRecorder(model, times, keep=keep, store_possible=store_possible, progress=progress)
    state = None
    for idx in order:
        t = -times[idx] if reverse else times[idx]
        err = None if errors is None else errors[idx]
        if state is None:
            state = init(model, t, positions[idx], errors=err)
        else:
            state = step(model, state, t, positions[idx], inplace=True, errors=err)
        rec.record(int(idx), state)
    return rec.result(state, _time.perf_counter() - t0)


class PassRecorder:
    """What a pass keeps of each sample: areas, the packed possible set, chosen masks.

    :func:`run_pass` records its own states; a mission whose observer runs during the
    fleet simulation (a strategy that reads the secure zone) records the online
    observer's states instead of running the same pass again afterwards.

    Parameters
    ----------
    model
        The observer model of the pass.
    times
        ``(K,)`` sample times.
    keep, store_possible, progress
        As in :func:`run_pass`.
    """

    def __init__(self, model: ObserverModel, times: Sequence[float], *, keep: Sequence[int] = (),
                 store_possible: bool = False,
                 progress: Callable[[int, float, float], None] | None = None):
        self.model = model
        self.times = np.asarray(times, dtype=float)
        K = len(self.times)
        self.area_in = np.zeros(K)
        self.area_out = np.zeros(K)
        self.keep = set(int(k) for k in keep)
        self.kept: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        ny, nx = model.grid.shape
        self.possible = PackedPlanes(K, ny, nx) if store_possible else None
        self._packed = None  # the packed plane of the last sample, reused
        self.progress = progress
        self._world_area = max(model.world.area, 1e-300)

    def record(self, idx: int, state) -> None:
        """Sample ``idx`` (original order) has observer state ``state``."""
        cell = self.model.grid.cell_area
        self.area_in[idx] = state.tile_area_inner.sum() * cell
        self.area_out[idx] = state.tile_area_outer.sum() * cell
        if self.possible is not None:  # packed straight from the bounds (bound.possible_packed)
            self._packed = possible_packed(self.model, state, self._packed)
            self.possible[idx] = self._packed
        if idx in self.keep:
            self.kept[idx] = secure_masks(self.model, state)
        if self.progress is not None:
            self.progress(idx, float(self.times[idx]), self.area_in[idx] / self._world_area)

    def result(self, state, elapsed_s: float) -> PassResult:
        """The pass, ``state`` being its last (the masks of the last sample)."""
        inner, outer = secure_masks(self.model, state)
        return PassResult(times=self.times, secure_area=self.area_in, secure_area_outer=self.area_out,
                          possible=self.possible, inner=inner, outer=outer, kept=self.kept,
                          elapsed_s=elapsed_s)


#: set bits of each byte value
_POPCOUNT = np.array([bin(v).count("1") for v in range(256)], np.uint8)


class SeaArea:
    """The sea in the cells a packed plane sets (``np.packbits`` along rows), in cells:
    the sum of their fractions in O, without unpacking the plane: whole cells by a count
    of bits, the cells the coast crosses one by one.

    Parameters
    ----------
    fraction
        ``(ny, nx)`` fraction of each cell in O (:attr:`WorldRaster.fraction`).
    """

    def __init__(self, fraction: np.ndarray):
        whole = fraction >= 1.0
        self.whole = np.packbits(whole, axis=-1)
        part = (fraction > 0.0) & ~whole
        self.rows, cols = np.nonzero(part)
        self.bytes = cols >> 3
        self.shifts = (7 - (cols & 7)).astype(np.uint8)
        self.weights = fraction[part].astype(np.float64)

    def of_packed(self, packed: np.ndarray) -> float:
        """Sum of the fractions of the cells set in ``packed``."""
        n = int(_POPCOUNT[packed & self.whole].sum(dtype=np.int64))
        bits = (packed[self.rows, self.bytes] >> self.shifts) & 1
        return n + float(self.weights[bits.astype(bool)].sum())


def unpack(packed: np.ndarray, nx: int) -> np.ndarray:
    """Inverse of ``np.packbits(mask, axis=-1)`` for masks of width ``nx``."""
    return np.unpackbits(packed, axis=-1, count=nx).astype(bool)


#: the least ``cells x samples`` of a pass for which :func:`run_smoother` runs the backward
#: pass in its own process when asked to choose (starting the process, importing the
#: package and loading the compiled kernels there, costs a few seconds)
CONCURRENT_MIN_WORK = 1e8


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # (not on every platform)
        return os.cpu_count() or 1


def concurrent_passes(world: WorldRaster, samples: int, concurrent: bool | None = None) -> bool:
    """Whether :func:`run_smoother` runs the backward pass in a process of its own.

    ``concurrent``: ``True`` or ``False`` decides; ``None``: when this machine has two
    cores or more, the pass holds at least :data:`CONCURRENT_MIN_WORK` cells x samples,
    and this process is not daemonic (a Dask worker's: a sweep's cases already fill
    the cores).
    """
    if concurrent is not None:
        return bool(concurrent)
    return (not mp.current_process().daemon and _cores() >= 2
            and world.grid.ny * world.grid.nx * samples >= CONCURRENT_MIN_WORK)


#: the child's program (its classes pickled under this module's name, not ``__main__``'s)
_CHILD = "from securezone.observer.pipeline import _backward_main; _backward_main()"


def _backward_main() -> None:
    """The child of :class:`BackwardProcess` (``python -c _CHILD FD_IN FD_OUT``): reads
    the pass's inputs, runs the backward pass, sends each sample's progress and then the
    result (or the error) back."""
    from multiprocessing.connection import Connection

    fd_in, fd_out = int(sys.argv[1]), int(sys.argv[2])
    out = Connection(fd_out, readable=False)
    try:
        with Connection(fd_in, writable=False) as inp:
            args, threads = inp.recv()
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        # (a caller gone: the next send fails and this process ends)
        res = run_pass(**args, reverse=True, store_possible=True,
                       progress=lambda k, t, f: out.send(("progress", k, t, f)))
        out.send(("result", res))
    except BrokenPipeError:
        pass
    except BaseException as e:  # noqa: BLE001 - everything goes back to the caller
        tb = traceback.format_exc()
        try:
            out.send(("error", e, tb))
        except BrokenPipeError:
            pass
        except Exception:  # (an error that does not pickle)
            out.send(("error", RuntimeError(f"{type(e).__name__}: {e}"), tb))
    finally:
        out.close()


class BackwardProcess:
    """The smoother's backward pass (:func:`run_pass` with ``reverse=True`` and the
    possible sets stored) in a process of its own, started by the constructor.

    The child is a fresh interpreter running this module (not a fork: numba's threads
    may already run here; not ``multiprocessing``'s spawn, which imports the caller's
    main script again, and a script without a ``__main__`` guard would run twice). It
    runs the same code on the same inputs, so the pass is the same to the bit. Its
    progress reaches ``progress`` whenever :meth:`poll` or :meth:`result` runs.

    Parameters
    ----------
    world, settings, times, positions, keep, errors
        As in :func:`run_pass`.
    progress
        Called as ``progress(k, t, secured_fraction)`` for each backward sample.
    """

    def __init__(self, world: WorldRaster, settings: ObserverSettings, times: Sequence[float],
                 positions: Sequence[np.ndarray], *, keep: Sequence[int] = (),
                 errors: Sequence[np.ndarray | None] | None = None,
                 progress: Callable[[int, float, float], None] | None = None):
        import subprocess
        import threading
        from multiprocessing.connection import Connection

        import numba

        import securezone

        self.progress = progress
        self._result: PassResult | None = None
        args = dict(world=world, settings=settings, times=np.asarray(times, float),
                    positions=list(positions), keep=list(keep),
                    errors=None if errors is None else list(errors))
        from_parent, to_child = os.pipe()
        from_child, to_parent = os.pipe()
        env = dict(os.environ)
        # the package where this process found it (a source tree on sys.path, a worktree)
        root = os.path.dirname(os.path.dirname(os.path.abspath(securezone.__file__)))
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        # idle OpenMP threads sleep: both passes share the cores (see securezone.cli.main)
        env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", _CHILD, str(from_parent), str(to_parent)],
                pass_fds=(from_parent, to_parent), env=env, stdin=subprocess.DEVNULL)
        finally:
            os.close(from_parent)
            os.close(to_parent)
        self._conn = Connection(from_child, writable=False)
        send = Connection(to_child, readable=False)

        def _send():  # (in a thread: the child reads its inputs once it has imported)
            try:
                with send:
                    send.send((args, numba.get_num_threads()))
            except OSError:
                pass  # the child ended first: result() says why

        self._sender = threading.Thread(target=_send, daemon=True)
        self._sender.start()

    def _handle(self, msg) -> None:
        kind = msg[0]
        if kind == "progress":
            if self.progress is not None:
                self.progress(*msg[1:])
        elif kind == "result":
            self._result = msg[1]
        else:
            err, tb = msg[1], msg[2]
            err.add_note("in the backward pass's process:\n" + tb)
            raise err

    def poll(self) -> None:
        """Pass on the progress the child has sent so far (never waits)."""
        while self._result is None and self._conn.poll():
            self._handle(self._conn.recv())

    def result(self) -> PassResult:
        """Wait for the backward pass and return it."""
        while self._result is None:
            try:
                msg = self._conn.recv()
            except EOFError:
                code = self._proc.wait()
                raise RuntimeError("the backward pass's process ended without a result (exit "
                                   f"code {code}; out of memory?)") from None
            self._handle(msg)
        return self._result

    def close(self) -> None:
        """End the child (if it still runs) and free the pipe."""
        if self._proc.poll() is None:
            self._proc.terminate()
        self._proc.wait()
        self._sender.join(timeout=5)
        self._conn.close()


@dataclass
class SmootherResult:
    """Forward, backward and smoothed secure areas (m²) per sample."""

    forward: PassResult
    backward: PassResult
    smoothed_area: np.ndarray
    smoothed_last: np.ndarray  # complete secure zone (inner) at the last sample


def run_smoother(
    world: WorldRaster,
    settings: ObserverSettings,
    times: Sequence[float],
    positions: Sequence[np.ndarray],
    *,
    keep: Sequence[int] = (),
    progress: Callable[[str, int, float, float], None] | None = None,
    errors: Sequence[np.ndarray | None] | None = None,
    forward: PassResult | None = None,
    concurrent: bool | None = None,
) -> SmootherResult:
    """Forward-backward smoother of section 4.2.

    The complete secure zone at sample k is ``S_f(k) ∪ S_b(k)``: a cell is proven
    free when the forward pass proves no intruder can have reached it undetected, or
    the backward pass proves that any intruder there will be detected later.
    ``forward``: the forward pass when it was already run (it must store the possible
    sets), e.g. recorded online by :class:`PassRecorder`.
    ``concurrent``: run the backward pass in a process of its own while the forward pass
    runs here (:class:`BackwardProcess`; the same result); ``None``: as
    :func:`concurrent_passes` chooses (only when the forward pass is run here).
    """

    def _bwd_progress(k, t, f):
        if progress:
            progress("backward", k, t, f)

    job = None
    if forward is None and concurrent_passes(world, len(times), concurrent):
        job = BackwardProcess(world, settings, times, positions, keep=keep, errors=errors,
                              progress=_bwd_progress)
    try:
        def _fwd_progress(k, t, f):
            if progress:
                progress("forward", k, t, f)
            if job is not None:
                job.poll()

        fwd = forward if forward is not None else run_pass(
            world, settings, times, positions, keep=keep, store_possible=True,
            progress=_fwd_progress if (progress or job) else None, errors=errors)
        if job is not None:
            bwd = job.result()
        else:
            bwd = run_pass(world, settings, times, positions, reverse=True, keep=keep,
                           store_possible=True, progress=_bwd_progress, errors=errors)
    finally:
        if job is not None:
            job.close()
    K = len(times)
    nx = world.grid.nx
    frac = world.fraction
    cell_area = world.grid.cell_area
    smoothed = np.zeros(K)
    sea = SeaArea(frac)
    total = frac.sum(dtype=np.float64)
    for k in range(K):
        smoothed[k] = (total - sea.of_packed(fwd.possible[k] & bwd.possible[k])) * cell_area
    last_possible = unpack(fwd.possible[-1] & bwd.possible[-1], nx)
    return SmootherResult(
        forward=fwd,
        backward=bwd,
        smoothed_area=smoothed,
        smoothed_last=world.outer & ~last_possible,
    )
