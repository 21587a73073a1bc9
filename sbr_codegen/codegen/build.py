"""Compile generated/<prefix>.c into a shared library (a build product, git-ignored).

The library is named after the SHA-256 of its C source, so a changed source is never
served by a stale library; it is built on first use and reused after that.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "generated"
BUILD = GENERATED / "build"
CFLAGS = ("-O3", "-fPIC", "-shared", "-std=c99")


class CompilerNotFound(RuntimeError):
    """No C compiler on this machine: the generated C cannot be built."""


def find_compiler() -> str:
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    raise CompilerNotFound(
        "no C compiler found (tried $CC, cc, gcc, clang): install gcc to build the "
        "generated code in generated/ (e.g. apt-get install gcc)")


def library_path(prefix: str, source: Path | None = None) -> Path:
    source = source or GENERATED / f"{prefix}.c"
    digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
    return BUILD / f"{prefix}-{digest}.so"


def ensure_built(prefix: str, extra_sources: tuple[Path, ...] = ()) -> Path:
    """Path of the compiled library for generated/<prefix>.c, building it if needed."""
    source = GENERATED / f"{prefix}.c"
    if not source.exists():
        raise FileNotFoundError(f"{source} is missing: run make regenerate")
    lib = library_path(prefix, source)
    if lib.exists():
        return lib
    cc = find_compiler()
    BUILD.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=BUILD, suffix=".so")
    os.close(fd)
    cmd = [cc, *CFLAGS, "-o", tmp, str(source), *map(str, extra_sources), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(tmp)
        raise RuntimeError(f"compiling {source.name} failed:\n{proc.stderr}")
    for old in BUILD.glob(f"{prefix}-*.so"):  # drop libraries of older sources
        old.unlink()
    os.replace(tmp, lib)
    return lib
