"""codac, imported on demand, and the FPU rounding mode it changes (see the package notes).

With the small conversions the other modules share (boxes, ranges, poses).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    pass



#: The install command named in every "codac is missing" message.
INSTALL_HINT = "pip install 'securezone[interval]'"

Bounds = tuple[float, float, float, float]


class CodacMissingError(InputError, ImportError):
    """codac is not installed: ``securezone.interval`` needs the ``interval`` extra.

    It is both an :class:`~securezone.errors.InputError` (the CLI prints it on one
    line and exits 2) and an :class:`ImportError`.
    """

    def __init__(self, message: str):
        InputError.__init__(self, message)


# --- floating-point rounding ----------------------------------------------------------
# codac 2.1.2 switches the FPU to rounding upward when it is imported (and on many
# calls), for the whole process (the mode is per thread), and its interval operations
# rely on that mode (under round-to-nearest, Interval(1)/Interval(3) is a single float
# that misses 1/3). Everything else (numpy, shapely's robust predicates, numba,
# hypothesis) expects round-to-nearest. So the import is followed by a return to
# round-to-nearest, every codac computation runs inside `codac_rounding()`, and
# Python callbacks from codac switch back to round-to-nearest around shapely calls.
# Without a C library exposing fesetround the mode is left as codac sets it.
_FE_UPWARD_BY_MACHINE = {
    "x86_64": 0x800,
    "amd64": 0x800,
    "i686": 0x800,
    "aarch64": 0x400000,
    "arm64": 0x400000,
}


class _Rounding:
    def __init__(self) -> None:
        self.libm: Any = None
        try:
            import ctypes
            import ctypes.util

            name = ctypes.util.find_library("m") or ctypes.util.find_library("c")
            lib = ctypes.CDLL(name) if name else None
            if lib is not None and hasattr(lib, "fegetround") and hasattr(lib, "fesetround"):
                self.libm = lib
        except OSError:  # pragma: no cover - exotic platforms
            self.libm = None
        import platform

        self.nearest = 0  # FE_TONEAREST on x86-64 and aarch64 (glibc, musl, macOS)
        self.codac = _FE_UPWARD_BY_MACHINE.get(platform.machine().lower())

    def get(self) -> int:
        return int(self.libm.fegetround()) if self.libm is not None else 0

    def set(self, mode: int | None) -> None:
        if self.libm is not None and mode is not None:
            self.libm.fesetround(int(mode))


_ROUNDING = _Rounding()
_CODAC: Any = None


class codac_rounding:  # noqa: N801 - used as a context manager, like a function
    """Context manager: run codac computations in the rounding mode codac needs.

    The caller's mode (normally round-to-nearest) is restored on exit.
    """

    def __enter__(self) -> None:
        self.prev = _ROUNDING.get()
        _ROUNDING.set(_ROUNDING.codac)

    def __exit__(self, *exc: object) -> None:
        _ROUNDING.set(self.prev)


class _nearest:  # noqa: N801
    """Context manager: round-to-nearest inside a callback from codac (shapely, numpy)."""

    def __enter__(self) -> None:
        self.prev = _ROUNDING.get()
        _ROUNDING.set(_ROUNDING.nearest)

    def __exit__(self, *exc: object) -> None:
        _ROUNDING.set(self.prev)


def require_codac() -> Any:
    """Import codac (once) or raise :class:`CodacMissingError` naming the install command.

    The import switches the FPU to rounding upward; the mode codac set is recorded
    for :class:`codac_rounding` and the caller's mode is restored.
    """
    global _CODAC
    if _CODAC is not None:
        return _CODAC
    import sys

    fresh = "codac" not in sys.modules
    before = _ROUNDING.get()
    try:
        import codac
    except ImportError as e:  # depends on the environment
        raise CodacMissingError(
            f"interval analysis needs codac, which is not installed ({e}); install it with: "
            f"{INSTALL_HINT}"
        ) from None
    after = _ROUNDING.get()
    if fresh and after != before:
        _ROUNDING.codac = after
    elif not fresh and after != _ROUNDING.nearest:
        _ROUNDING.codac = after  # imported earlier by someone else, mode still codac's
    if _ROUNDING.codac is None:  # pragma: no cover - unknown machine, mode unchanged
        _ROUNDING.codac = after
    _ROUNDING.set(_ROUNDING.nearest if not fresh else before)
    _CODAC = codac
    return codac


def _in_codac_mode(fn: Callable) -> Callable:
    """Decorator: import codac, then run ``fn`` inside :class:`codac_rounding`."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        require_codac()
        with codac_rounding():
            return fn(*args, **kwargs)

    return wrapper


def import_codac() -> Any:
    """The codac module, imported without leaving the process rounding upward.

    Run codac computations of your own inside ``with codac_rounding():``.
    """
    return require_codac()


def have_codac() -> bool:
    """True when codac can be imported."""
    try:
        require_codac()
    except CodacMissingError:
        return False
    return True


# --- small helpers ------------------------------------------------------------------
def _outward(lo: float, hi: float, rel: float = 1e-12) -> tuple[float, float]:
    """``[lo, hi]`` widened by a few ulps and ``rel`` of its scale (safe side)."""
    pad = rel * (abs(lo) + abs(hi) + (hi - lo)) + 4 * math.ulp(max(abs(lo), abs(hi), 1e-300))
    return lo - pad, hi + pad


def _ivbox(c: Any, b: Sequence[float]) -> Any:
    """codac ``IntervalVector`` for ``(xmin, ymin, xmax, ymax)``."""
    return c.IntervalVector([[float(b[0]), float(b[2])], [float(b[1]), float(b[3])]])


def _box_bounds(x: Any) -> tuple[float, float, float, float]:
    return (x[0].lb(), x[1].lb(), x[0].ub(), x[1].ub())


def _check_range(d: float, what: str = "range") -> float:
    d = float(d)
    if not (math.isfinite(d) and d > 0):
        raise InputError(f"{what} must be a positive number of metres, got {d!r}")
    return d


def _as_poses(robots: Any) -> np.ndarray:
    """``(n, 2)`` positions or ``(n, 3)`` poses ``(x, y, heading)`` as a float array."""
    p = np.asarray(robots, dtype=float)
    if p.ndim == 1 and p.size in (2, 3):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise InputError(
            f"robots must be an (n, 2) array of positions or (n, 3) of poses (x, y, heading), "
            f"got shape {p.shape}"
        )
    if not np.isfinite(p).all():
        raise InputError("robot positions must be finite numbers")
    return p
