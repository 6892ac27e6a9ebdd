"""Progress reporting that the library emits and the CLI decides how to show.

The library calls :func:`progress` around long loops; by default nothing is
shown. The CLI installs a terminal bar with :func:`set_reporter` (only on a
terminal, quiet in logs and CI).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import TypeVar

T = TypeVar("T")

# reporter(stage, done, total) -> None ; total may be None
_reporter: Callable[[str, int, int | None], None] | None = None


def set_reporter(reporter: Callable[[str, int, int | None], None] | None) -> None:
    """Install (or remove, with ``None``) the function that shows progress."""
    global _reporter
    _reporter = reporter


def report(stage: str, done: int, total: int | None = None) -> None:
    if _reporter is not None:
        _reporter(stage, done, total)


def progress(iterable: Iterable[T], stage: str, total: int | None = None) -> Iterator[T]:
    """Yield from ``iterable`` and report how far it got."""
    if total is None and hasattr(iterable, "__len__"):
        total = len(iterable)  # type: ignore[arg-type]
    done = 0
    report(stage, 0, total)
    for item in iterable:
        yield item
        done += 1
        report(stage, done, total)


class TerminalBar:
    """A one-line bar on stderr, redrawn at most ten times a second."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self._last = 0.0
        self._stage = None

    def __call__(self, stage: str, done: int, total: int | None) -> None:
        now = time.monotonic()
        finished = total is not None and done >= total
        if stage == self._stage and not finished and now - self._last < 0.1:
            return
        self._last, self._stage = now, stage
        if total:
            frac = min(done / total, 1.0)
            bar = "#" * int(frac * 30)
            line = f"\r{stage:<24} [{bar:<30}] {100 * frac:5.1f}%"
        else:
            line = f"\r{stage:<24} {done}"
        self.stream.write(line + ("\n" if finished else ""))
        self.stream.flush()


@contextmanager
def timed(stage: str, timings: dict | None = None):
    """Record the wall time of a block into ``timings[stage]`` (seconds)."""
    t0 = time.perf_counter()
    try:
        yield
    finally:
        if timings is not None:
            timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - t0
