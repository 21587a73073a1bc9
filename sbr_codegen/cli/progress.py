"""A progress bar with an ETA for the long commands (reproduce, sweep, calibrate, crosscheck,
the fuzz campaign), on a terminal only: quiet when stderr is not a TTY, under CI (``$CI``
set) and when asked for machine output."""

from __future__ import annotations

import os
import sys

from tqdm import tqdm


def wanted(quiet: bool = False) -> bool:
    """Whether to draw a bar: stderr is a terminal, not under CI, not ``quiet``."""
    return not quiet and not os.environ.get("CI") and sys.stderr.isatty()


def bar(total: int, unit: str, quiet: bool = False) -> tqdm:
    """A bar over ``total`` ``unit``s on stderr (disabled where :func:`wanted` says no)."""
    return tqdm(total=total, unit=unit, file=sys.stderr, disable=not wanted(quiet),
                dynamic_ncols=True, leave=False)


def say(b: tqdm, line: str) -> None:
    """A line on stderr that the bar, if drawn, stays below."""
    if b.disable:
        print(line, file=sys.stderr, flush=True)
    else:
        b.write(line, file=sys.stderr)
