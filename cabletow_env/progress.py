"""Progress reporting that suits both a terminal and a log file.

On a terminal, :func:`progress_bar` is a tqdm bar.  When the stream is not a
terminal (``cabletow train ... > train.log 2>&1``), a tqdm bar would append a
carriage-return update several times a second to one endless line; instead
:class:`LineProgress` writes one plain line (``desc: n/total unit (pct%),
rate``) at most every ``interval_s`` seconds, plus one at the end, so a
day-long run leaves about one line a minute.
"""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, TextIO

__all__ = ["progress_bar", "LineProgress", "LOG_INTERVAL_S"]

#: Seconds between two progress lines in a log file.
LOG_INTERVAL_S = 60.0


class LineProgress:
    """The subset of tqdm's interface the project uses (update, set_postfix, close), as timed log lines."""

    def __init__(self, total: int | None, desc: str = "", unit: str = "it", initial: int = 0,
                 stream: TextIO | None = None, interval_s: float = LOG_INTERVAL_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not interval_s > 0:
            raise ValueError(f"interval_s must be positive, got {interval_s!r}")
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self.stream = stream if stream is not None else sys.stderr
        self.interval_s, self.clock = interval_s, clock
        self._t0 = self._last = clock()
        self._n0 = initial
        self._postfix = ""
        self._closed = False

    def update(self, k: int = 1) -> None:
        self.n += k
        now = self.clock()
        if now - self._last >= self.interval_s:
            self._last = now
            self._write(now)

    def set_postfix(self, values: dict[str, Any] | None = None, **kw: Any) -> None:
        items = {**(values or {}), **kw}
        self._postfix = ", ".join(f"{k}={v}" for k, v in items.items())

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._write(self.clock())

    def _write(self, now: float) -> None:
        done = f"{self.n}/{self.total}" if self.total else f"{self.n}"
        pct = f" ({100.0 * self.n / self.total:.0f}%)" if self.total else ""
        rate = (self.n - self._n0) / max(now - self._t0, 1e-9)
        tail = f", {self._postfix}" if self._postfix else ""
        self.stream.write(f"{self.desc}: {done} {self.unit}{pct}, {rate:.1f} {self.unit}/s{tail}\n")
        self.stream.flush()


def progress_bar(total: int | None, desc: str = "", unit: str = "it", initial: int = 0, leave: bool = True,
                 stream: TextIO | None = None, **tqdm_kwargs: Any):
    """A tqdm bar on a terminal, else a :class:`LineProgress` on the same stream (stderr by default)."""
    stream = stream if stream is not None else sys.stderr
    isatty = getattr(stream, "isatty", None)
    if isatty is not None and isatty():
        from tqdm.auto import tqdm

        return tqdm(total=total, desc=desc, unit=unit, initial=initial, leave=leave, file=stream, **tqdm_kwargs)
    return LineProgress(total, desc=desc, unit=unit, initial=initial, stream=stream)
