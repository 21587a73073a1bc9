"""Timing, in one place: seconds per named part of a command, the best of repeated calls,
and the machine a measurement was taken on.

A :class:`PartTimes` is a context manager factory: ``with times("files"): ...`` adds the
block's wall time to ``times.seconds["files"]``. Parts measured in worker processes are
merged with :meth:`PartTimes.add`, so concurrent parts sum to more than the wall time.
:func:`best_of` is what every benchmark times with; :func:`machine` names the machine beside
every benchmark result (a slower machine then reads as such).
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path


class PartTimes:
    """Seconds per part, summed over every timed block (and every merged process)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, part: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[part] = self.seconds.get(part, 0.0) + time.perf_counter() - t0

    def add(self, seconds: Mapping[str, float]) -> None:
        """Merge the parts measured elsewhere (e.g. in a worker process)."""
        for part, s in seconds.items():
            self.seconds[part] = self.seconds.get(part, 0.0) + s


def best_of(fn: Callable[[], object], reps: int,
            clock: Callable[[], float] = time.perf_counter) -> float:
    """Best wall time (or, with ``clock=time.process_time``, CPU time) of ``reps`` calls
    of ``fn``.

    Parameters
    ----------
    fn : callable
        What to time (called with no argument).
    reps : int
        How many times to call it.
    clock : callable, optional
        The clock (default the wall clock, ``time.perf_counter``).

    Returns
    -------
    float
        The shortest of the ``reps`` times [s] (other load on the machine only ever
        lengthens a call, so the minimum is the least disturbed).
    """
    best = float("inf")
    for _ in range(reps):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def machine() -> str:
    """The CPU model, core count, OS and Python of this machine (one line)."""
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}, " \
           f"Python {platform.python_version()}"
