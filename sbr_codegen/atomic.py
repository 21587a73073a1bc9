"""Atomic file writes (temp file in the same folder + rename): no half-written outputs.

The one writer of every file the project produces (generated code, results, reports);
:func:`staged_folder` makes a whole command's output folder appear at once, or not at all.
"""

from __future__ import annotations

import contextlib
import glob
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path


def write_with(path: Path, writer: Callable[[Path], None]) -> None:
    """Call ``writer(tmp_path)`` and move the result onto ``path`` only if it succeeded."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        writer(Path(tmp))
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def write_text(path: Path, text: str) -> None:
    write_with(path, lambda p: p.write_text(text, encoding="utf-8"))


def existing_ancestor(path: Path) -> Path:
    """The nearest of ``path``'s parents that exists (``path``'s folder is created there)."""
    for parent in Path(os.path.abspath(path)).parents:
        if parent.exists():
            return parent
    return Path(os.path.abspath(os.sep))


#: After the prefix: the PID, a dot and mkdtemp's 8 random characters.
_STAGING = re.compile(r"(?P<pid>[0-9]+)\.[a-z0-9_]{8}")


def _staging_prefix(out: Path) -> str:
    """The name of every staging folder of ``out`` starts with this, then the PID of the
    process that writes into it and a dot."""
    return f".{out.name or 'out'}."


def remove_stale_staging(out: Path) -> list[Path]:
    """Remove the staging folders of ``out`` whose process is gone (a run killed with
    SIGKILL, or the machine lost power, leaves its folder behind); the folders of a run
    still going are kept. Returns the folders removed."""
    prefix, removed = _staging_prefix(out), []
    for entry in existing_ancestor(out).glob(glob.escape(prefix) + "*"):
        name = _STAGING.fullmatch(entry.name[len(prefix):])
        if not (name and entry.is_dir() and not entry.is_symlink()):
            continue
        try:
            os.kill(int(name["pid"]), 0)
            continue  # alive (or another user's): not stale
        except ProcessLookupError:
            pass
        except OSError:
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


@contextlib.contextmanager
def staged_folder(out: Path) -> Iterator[Path]:
    """A hidden temporary folder beside ``out`` to write a command's outputs into: it
    becomes ``out`` (or is merged into an existing ``out``, file by file) when the block
    ends normally and is removed if it raises, so a failed or refused command leaves
    nothing behind (no folder, no partial file). Its name carries this process's PID, so
    the next run into ``out`` removes it if this one was killed without a chance to
    (:func:`remove_stale_staging`)."""
    out = Path(out)
    remove_stale_staging(out)
    tmp = Path(tempfile.mkdtemp(dir=existing_ancestor(out),
                                prefix=f"{_staging_prefix(out)}{os.getpid()}."))
    os.chmod(tmp, 0o755)
    try:
        yield tmp
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.exists():
            _merge(tmp, out)
        else:
            os.rename(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _merge(src: Path, dst: Path) -> None:
    for entry in sorted(src.iterdir()):
        target = dst / entry.name
        if entry.is_dir() and target.is_dir():
            _merge(entry, target)
        else:
            os.replace(entry, target)
