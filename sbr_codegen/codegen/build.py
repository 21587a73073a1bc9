"""Compile generated/*.c and the rollout driver into one shared library (a build product).

The library is named after the SHA-256 of its sources and flags, so a changed source is
never served by a stale library; it is built on first use and reused after that.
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
RUNTIME_C = ROOT / "sbr_codegen" / "csrc" / "rollout.c"
# Built on the machine that runs it, so -march=native is safe. Reciprocal math (x/y as
# x*(1/y), about 1 ulp) buys 10-20 %; -ffast-math is NOT used: its -ffinite-math-only
# would let the compiler assume away the NaN checks of the rollout's fall detection.
OPTFLAGS = ("-O3", "-march=native", "-fno-math-errno", "-fno-trapping-math", "-fno-signed-zeros",
            "-freciprocal-math")
CFLAGS = (*OPTFLAGS, "-fPIC", "-shared", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-pthread")


class CompilerNotFound(RuntimeError):
    """No C compiler on this machine: the generated C cannot be built."""


def find_compiler() -> str:
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    raise CompilerNotFound(
        "no C compiler found (tried $CC, cc, gcc, clang): install gcc to build the "
        "generated code in generated/ (e.g. apt-get install gcc)")


def sources() -> list[Path]:
    """Every C file of the runtime library: the generated models and the rollout driver."""
    models = sorted(GENERATED.glob("*.c"))
    if not models:
        raise FileNotFoundError(f"no generated C in {GENERATED}: run make regenerate")
    return [*models, RUNTIME_C]


def library_path(srcs: list[Path] | None = None) -> Path:
    h = hashlib.sha256(" ".join(CFLAGS).encode())
    for src in srcs or sources():
        h.update(src.name.encode() + b"\0" + src.read_bytes())
    return BUILD / f"sbr_runtime-{h.hexdigest()[:16]}.so"


def ensure_built() -> Path:
    """Path of the compiled runtime library, building it if missing or stale."""
    srcs = sources()
    lib = library_path(srcs)
    if lib.exists():
        return lib
    cc = find_compiler()
    BUILD.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=BUILD, suffix=".so")
    os.close(fd)
    proc = subprocess.run([cc, *CFLAGS, "-o", tmp, *map(str, srcs), "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(tmp)
        raise RuntimeError(f"compiling the generated code failed:\n{proc.stderr}")
    for old in BUILD.glob("sbr_runtime-*.so"):  # drop libraries of older sources
        old.unlink()
    os.replace(tmp, lib)
    return lib
