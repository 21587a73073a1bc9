"""The MuJoCo plant's C library (``csrc/mujoco_plant.c``), built against the ``mujoco`` wheel.

MuJoCo comes from the ``mujoco`` wheel (the ``mujoco`` extra): its ``libmujoco.so.<version>``
and ``include/mujoco/`` are found without importing the Python package, and the plant's C
is compiled against them into ``sbr_mujoco-<hash>.so`` beside the runtime library (same
cache rules as :mod:`sbr_codegen.runtime.build`, the hash over the source, the generated
header, the flags and the MuJoCo library's path), linked with an rpath to the wheel's
folder: no system install.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import os
import subprocess
import tempfile
from functools import cache
from pathlib import Path

from sbr_codegen.runtime import build

SOURCE = Path(__file__).resolve().parent / "csrc" / "mujoco_plant.c"
EXTRA = "pip install 'sbr-codegen[mujoco]' (or make install)"


class MujocoMissing(RuntimeError):
    """The ``mujoco`` extra is not installed."""


def wheel_folder() -> Path | None:
    """The installed ``mujoco`` package's folder.

    Returns
    -------
    Path or None
        The folder with libmujoco.so.* and include/, or None if the package is missing.
    """
    spec = importlib.util.find_spec("mujoco")
    if spec is None or not spec.submodule_search_locations:
        return None
    folder = Path(next(iter(spec.submodule_search_locations)))
    if not (folder / "include" / "mujoco" / "mujoco.h").is_file() or not _libmujoco(folder):
        return None
    return folder


def _libmujoco(folder: Path) -> Path | None:
    libs = sorted(folder.glob("libmujoco.so.*"))
    return libs[-1] if libs else None


def missing() -> str | None:
    """Why the MuJoCo plant cannot run here.

    Returns
    -------
    str or None
        One line naming the extra to install, or None if it can run.
    """
    if wheel_folder() is None:
        return f"the MuJoCo plant needs the mujoco extra: {EXTRA}"
    return None


@cache
def library() -> ctypes.CDLL:
    """The compiled MuJoCo plant (built on first use, then cached by its hash).

    Returns
    -------
    ctypes.CDLL
        The library (:class:`MujocoMissing` without the extra).
    """
    folder = wheel_folder()
    if folder is None:
        raise MujocoMissing(missing())
    libmj = _libmujoco(folder)
    gen = build.generated_dir()
    flags = (*build.OPTFLAGS, "-fPIC", "-shared", "-std=c99", "-D_POSIX_C_SOURCE=200809L",
             f"-I{gen}", f"-I{folder / 'include'}")
    link = (f"-L{folder}", f"-l:{libmj.name}", f"-Wl,-rpath,{folder}", "-lm")
    h = hashlib.sha256(" ".join((*flags, *link)).encode())
    for src in (SOURCE, gen / "sbr_paper.h"):
        h.update(src.name.encode() + b"\0" + src.read_bytes())
    path = build.build_dir() / f"sbr_mujoco-{h.hexdigest()[:16]}.so"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".so")
        os.close(fd)
        proc = subprocess.run([build.find_compiler(), *flags, "-o", tmp, str(SOURCE), *link],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            os.unlink(tmp)
            raise RuntimeError(f"compiling the MuJoCo plant failed:\n{proc.stderr}")
        for old in path.parent.glob("sbr_mujoco-*.so"):
            old.unlink()
        os.chmod(tmp, 0o755)
        os.replace(tmp, path)
    lib = ctypes.CDLL(str(path))
    vp, P = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)
    for fn, res, args in (("sbr_mj_model_new", vp, [ctypes.c_char_p, ctypes.c_int,
                                                    ctypes.c_char_p, ctypes.c_int]),
                          ("sbr_mj_model_free", None, [vp]), ("sbr_mj_run_new", vp, [vp]),
                          ("sbr_mj_run_free", None, [vp]),
                          ("sbr_mj_rest_height", ctypes.c_double, [vp]),
                          ("sbr_mj_reset", ctypes.c_int, [vp, P, P]),
                          ("sbr_mj_derivative", None, [vp, P, P, P]),
                          ("sbr_mj_energy", ctypes.c_double, [vp]),
                          ("sbr_mj_step", ctypes.c_int, [vp, P, P, P, ctypes.c_double, P]),
                          ("sbr_mj_measure", None, [vp, P]), ("sbr_mj_data", vp, [vp]),
                          ("sbr_mj_mjmodel", vp, [vp]),
                          ("sbr_mj_sensor_adr", ctypes.c_int, [vp, ctypes.c_char_p]),
                          ("sbr_mj_attach", None, [vp, ctypes.POINTER(ctypes.c_int),
                                                   ctypes.c_int]),
                          ("sbr_mj_sense", ctypes.c_int, [vp, P])):
        f = getattr(lib, fn)
        f.restype, f.argtypes = res, args
    return lib
