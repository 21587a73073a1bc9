"""Temporary copies of the tree for mutation runs (the checkout is never modified)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def tree_files(source: Path) -> list[str]:
    """The files of the checkout at ``source``: tracked and untracked, minus ignored."""
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=source,
                         check=True, capture_output=True, text=True).stdout
    return [f for f in out.splitlines() if (source / f).is_file() or (source / f).is_symlink()]


def copy_tree(source: Path, target: Path) -> Path:
    """Copy the checkout at ``source`` into ``target`` (created; must not exist), with the
    compiled library if there is one (it is named after its sources' hash, so a copy whose
    C changes rebuilds it)."""
    target.mkdir(parents=True)
    for rel in tree_files(source):
        dst = target / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if (source / rel).is_symlink():  # sbr_codegen/derivation -> ../derivation: in the copy
            dst.symlink_to(os.readlink(source / rel))
        else:
            shutil.copy2(source / rel, dst)
    built = source / "generated" / "build"
    if built.is_dir():
        shutil.copytree(built, target / "generated" / "build")
    return target


def replace_once(path: Path, old: str, new: str) -> None:
    """Replace the one occurrence of ``old`` in ``path`` (ValueError unless exactly one)."""
    text = path.read_text()
    count = text.count(old)
    if count != 1:
        raise ValueError(f"{path.name}: {old!r} occurs {count} times, expected once")
    path.write_text(text.replace(old, new))
