"""Wall seconds spent per named part of a command (simulate, metrics, files, figures, ...).

A :class:`PartTimes` is a context manager factory: ``with times("files"): ...`` adds the
block's wall time to ``times.seconds["files"]``. Parts measured in worker processes are
merged with :meth:`PartTimes.add`, so concurrent parts sum to more than the wall time.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager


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
