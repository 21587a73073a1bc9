"""Time the whole derivation + exact check (issue target: <= 20 s), in a fresh process."""

from __future__ import annotations

import json
import subprocess
import sys
import time

CODE = "from derivation import check; check.verdict(check.compare())"


def main(argv: list[str] | None = None) -> int:
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", CODE], check=True)
        runs.append(time.perf_counter() - t0)
    out = {"derive_and_check_seconds": {"min": min(runs), "runs": runs}}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
