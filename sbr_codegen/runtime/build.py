"""Compile the generated C and the rollout driver into one shared library (a build product).

Where the sources are: in a checkout, the top-level ``generated/`` (the one source,
written only by ``make regenerate``); in an installed wheel, the same files packaged as
``sbr_codegen/_generated`` (see ``pyproject.toml``). The library is named after the
SHA-256 of its sources and flags, so a changed source is never served by a stale library;
it is built on first use into ``<generated>/build/`` when that folder is writable, else
into the user cache (``$SBR_CODEGEN_CACHE``, ``$XDG_CACHE_HOME/sbr-codegen`` or
``~/.cache/sbr-codegen``). Nothing here imports SymPy or CasADi.

``python -m sbr_codegen.runtime.build`` builds it and prints the path.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
CSRC = PACKAGE / "runtime" / "csrc"
#: Built on the machine that runs it, so -march=native is safe. Reciprocal math (x/y as
#: x*(1/y), about 1 ulp) buys 10-20 %; -ffast-math is NOT used: its -ffinite-math-only
#: would let the compiler assume away the NaN checks of the rollout's fall detection.
#: -fno-semantic-interposition: CasADi's helpers (casadi_sq, casadi_fmax) are global
#: functions, which in a shared library are otherwise called through the PLT (a call that
#: spills every live floating-point register) instead of inlined: 23 calls per EKF
#: prediction and per RK4 step (3.6 % of a closed-loop step's instructions, callgrind).
#: -fno-plt: the libm calls (about 20 per closed-loop period) go through the GOT directly,
#: without the PLT's extra jump.
OPTFLAGS = ("-O3", "-march=native", "-fno-math-errno", "-fno-trapping-math", "-fno-signed-zeros",
            "-freciprocal-math", "-fno-semantic-interposition", "-fno-plt")


class CompilerNotFound(RuntimeError):
    """No C compiler on this machine: the generated C cannot be built."""


def generated_dir() -> Path:
    """The folder of the generated C, headers and manifest.json (checkout or wheel).

    Returns
    -------
    Path
        The checkout's ``generated/`` or the wheel's ``sbr_codegen/_generated``
        (FileNotFoundError if neither holds a manifest).
    """
    checkout = PACKAGE.parent / "generated"
    if (checkout / "manifest.json").is_file() and (PACKAGE.parent / "pyproject.toml").is_file():
        return checkout
    packaged = Path(str(resources.files("sbr_codegen") / "_generated"))
    if (packaged / "manifest.json").is_file():
        return packaged
    raise FileNotFoundError(f"no generated code in {checkout} or {packaged}: run make regenerate")


def _writable(folder: Path) -> bool:
    folder.mkdir(parents=True, exist_ok=True)
    return os.access(folder, os.W_OK)


def build_dir() -> Path:
    """Where compiled libraries go: beside the sources if writable, else the user cache.

    Returns
    -------
    Path
        ``$SBR_CODEGEN_CACHE`` if set, else ``<generated>/build`` if writable, else
        ``$XDG_CACHE_HOME/sbr-codegen`` (default ``~/.cache/sbr-codegen``).
    """
    if os.environ.get("SBR_CODEGEN_CACHE"):
        return Path(os.environ["SBR_CODEGEN_CACHE"])
    beside = generated_dir() / "build"
    try:
        if _writable(beside):
            return beside
    except OSError:
        pass
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "sbr-codegen"


def find_compiler() -> str:
    """The C compiler to build with: ``$CC``, else the first of cc, gcc, clang found.

    Returns
    -------
    str
        Its path (:class:`CompilerNotFound` if there is none).
    """
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    raise CompilerNotFound(
        "no C compiler found (tried $CC, cc, gcc, clang): install gcc to build the "
        "generated code (e.g. apt-get install gcc)")


@dataclass(frozen=True)
class BuildConfig:
    """What goes into the runtime library and how it is compiled.

    Parameters
    ----------
    generated : Path
        The folder of the generated C and headers.
    runtime_c : tuple of Path
        The hand-written drivers (``runtime/csrc/*.c``).
    optflags : tuple of str, optional
        Optimisation flags (default :data:`OPTFLAGS`).
    """

    generated: Path
    runtime_c: tuple[Path, ...]
    optflags: tuple[str, ...] = OPTFLAGS

    @property
    def cflags(self) -> tuple[str, ...]:
        """Every compiler flag: the optimisation flags, then those of a shared C99 library
        with POSIX threads that includes the generated headers."""
        return (*self.optflags, "-fPIC", "-shared", "-std=c99", "-D_POSIX_C_SOURCE=200809L",
                "-pthread", f"-I{self.generated}")

    def sources(self) -> list[Path]:
        """Every C file of the library: the generated models, then the runtime drivers.

        Returns
        -------
        list of Path
            The sources (FileNotFoundError if no generated C exists).
        """
        models = sorted(self.generated.glob("*.c"))
        if not models:
            raise FileNotFoundError(f"no generated C in {self.generated}: run make regenerate")
        return [*models, *self.runtime_c]

    def digest(self) -> str:
        """SHA-256 over flags, sources and the headers they include.

        Returns
        -------
        str
            Its first 16 hexadecimal digits (the library's name carries them).
        """
        h = hashlib.sha256(" ".join(self.optflags).encode())
        for src in [*self.sources(), *sorted(self.generated.glob("*.h"))]:
            h.update(src.name.encode() + b"\0" + src.read_bytes())
        return h.hexdigest()[:16]


def default_config() -> BuildConfig:
    """The library of this installation: the generated code and every runtime driver.

    Returns
    -------
    BuildConfig
        Built from :func:`generated_dir` and ``runtime/csrc/*.c``.
    """
    return BuildConfig(generated_dir(), tuple(sorted(CSRC.glob("*.c"))))


def library_path(cfg: BuildConfig | None = None) -> Path:
    """Where the library of ``cfg`` is (or will be) built.

    Parameters
    ----------
    cfg : BuildConfig, optional
        What to build (default :func:`default_config`).

    Returns
    -------
    Path
        ``<build_dir>/sbr_runtime-<digest>.so``.
    """
    cfg = cfg or default_config()
    return build_dir() / f"sbr_runtime-{cfg.digest()}.so"


@cache
def ensure_built(cfg: BuildConfig | None = None) -> Path:
    """Path of the compiled runtime library, building it if missing or stale.

    Parameters
    ----------
    cfg : BuildConfig, optional
        What to build (default :func:`default_config`).

    Returns
    -------
    Path
        The library (:class:`CompilerNotFound` without a C compiler, RuntimeError with
        the compiler's output if compiling fails).
    """
    cfg = cfg or default_config()
    lib = library_path(cfg)
    if lib.exists():
        return lib
    cc = find_compiler()
    lib.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=lib.parent, suffix=".so")
    os.close(fd)
    proc = subprocess.run([cc, *cfg.cflags, "-o", tmp, *map(str, cfg.sources()), "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(tmp)
        raise RuntimeError(f"compiling the generated code failed:\n{proc.stderr}")
    for old in lib.parent.glob("sbr_runtime-*.so"):  # drop libraries of older sources
        old.unlink()
    os.chmod(tmp, 0o755)
    os.replace(tmp, lib)
    return lib


def main(argv: list[str] | None = None) -> int:
    """``python -m sbr_codegen.runtime.build``: build the library and print its path.

    Parameters
    ----------
    argv : list of str, optional
        Ignored (the command takes no argument).

    Returns
    -------
    int
        The exit status, 0.
    """
    del argv
    print(f"built {ensure_built()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
