"""A progress line on stderr: a redrawn bar with rate and ETA on a terminal, tenths in a log."""

from __future__ import annotations

import sys
import time
from typing import TextIO

from .._checks import check_bool, check_count
from ..errors import InvalidTypeError

__all__ = ["Progress"]


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


class Progress:
    """Count finished items and draw ``[####....] done/total unit  rate unit/s  ETA m:ss``.

    Parameters
    ----------
    total : int
        Items expected (≥ 0).
    stream : text file
        Where the bar goes (usually ``sys.stderr``); anything with ``write`` (unused when
        not ``enabled``).
    enabled : bool
        Draw nothing when False (the counts still advance).
    unit : str, optional
        What is counted (``"views"``, ``"pairs"``).

    Notes
    -----
    A terminal gets a bar redrawn in place at most 10 times a second; anything else (a log
    file) one line per tenth of the work.
    """

    def __init__(self, total: int, stream: TextIO, enabled: bool, unit: str = "items"):
        total = check_count("total", total, 0, sys.maxsize)
        enabled = check_bool("enabled", enabled)
        if enabled and not callable(getattr(stream, "write", None)):
            raise InvalidTypeError(
                f"stream must be a text file (with write) to draw on; got {type(stream).__name__}"
            )
        if not isinstance(unit, str):
            raise InvalidTypeError(f"unit must be a str; got {type(unit).__name__}")
        self.total, self.done, self.stream, self.enabled = total, 0, stream, enabled
        self.unit = unit
        self.start = self._last = time.perf_counter()
        isatty = getattr(stream, "isatty", None)
        self.tty = bool(isatty()) if callable(isatty) else False

    def advance(self, count: int = 1) -> None:
        """Add ``count`` finished items and redraw when due."""
        before, self.done = self.done, self.done + count
        if not self.enabled or count == 0:
            return
        total = max(self.total, 1)
        now = time.perf_counter()
        if self.tty:
            if now - self._last < 0.1 and self.done < self.total:
                return
        elif 10 * before // total == 10 * self.done // total:
            return
        self._last = now
        width = 30
        filled = min(width, width * self.done // total)
        elapsed = max(now - self.start, 1e-9)
        rate = self.done / elapsed
        eta = (self.total - self.done) / rate if rate > 0 else 0.0
        start, end = ("\r", "") if self.tty else ("", "\n")
        self.stream.write(
            f"{start}[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} "
            f"{self.unit}  {rate:.1f} {self.unit}/s  ETA {_duration(eta)}{end}"
        )
        self.stream.flush()

    def close(self) -> None:
        """End the redrawn line (terminal only)."""
        if self.enabled and self.tty and self.done:
            self.stream.write("\n")
            self.stream.flush()
