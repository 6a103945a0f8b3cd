"""Progress of long runs: a tqdm bar on a terminal, a line every few seconds otherwise.

One helper for every long computation (a mission, an observer pass, a sweep): the bar is
an option of the library call (``progress=None`` decides from the terminal,
``True``/``False`` force it), never a side effect of importing anything.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]

#: seconds between two lines when stderr is not a terminal (logs, CI, batch jobs)
LINE_EVERY_S = 10.0


class Progress:
    """A tqdm-compatible progress report (``update``, ``set_postfix_str``, ``close``).

    Parameters
    ----------
    total
        Number of steps.
    label
        What runs (``"mission"``, ``"observe"``).
    enabled
        ``None``: a bar on a terminal, else a plain line every :data:`LINE_EVERY_S`
        seconds; ``True``: a bar; ``False``: nothing.
    stream
        Where to write (default ``sys.stderr``).
    unit, initial
        What a step is (``"case"`` for a sweep) and how many are already done.
    """

    def __init__(self, total: int, label: str, enabled: bool | None = None, *,
                 stream: TextIO | None = None, every_s: float = LINE_EVERY_S,
                 unit: str = "step", initial: int = 0):
        self.total, self.label, self.done, self.status = int(total), label, int(initial), ""
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.bar = None
        self.lines = enabled is None and not tty
        self.every_s = every_s
        self._t0 = self._last = time.monotonic()
        if enabled or (enabled is None and tty):
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, desc=label, unit=unit, initial=self.done,
                            file=self.stream, leave=False, dynamic_ncols=True)

    def set_postfix_str(self, status: str, refresh: bool = False) -> None:
        self.status = status
        if self.bar is not None:
            self.bar.set_postfix_str(status, refresh=refresh)

    def update(self, n: int = 1) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self.lines:
            now = time.monotonic()
            if now - self._last >= self.every_s:
                self._last = now
                pct = 100.0 * self.done / max(self.total, 1)
                print(f"{self.label}: {self.done}/{self.total} {self.unit}s ({pct:.0f}%), "
                      f"{now - self._t0:.0f} s" + (f", {self.status}" if self.status else ""),
                      file=self.stream, flush=True)

    def callback(self, status):
        """``progress(k, t, fraction)`` for :func:`securezone.observer.pipeline.run_pass`."""
        def cb(k, t, frac):
            self.set_postfix_str(status(k, t, frac))
            self.update(1)
        return cb

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
