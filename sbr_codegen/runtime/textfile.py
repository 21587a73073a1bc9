"""Text input validated as text before it is parsed, and user values shortened for the
one line of a refusal.

A text file must be a readable regular file (not a folder, a device or a pipe) of at
most :data:`MAX_FILE_BYTES`, UTF-8 (a leading BOM is dropped) without NUL characters;
TOML nested beyond Python's recursion limit, or with a number literal too long to
convert, is refused like any other invalid TOML. Every refusal is one :class:`TextError`
line naming the file.
"""

from __future__ import annotations

import codecs
import reprlib
import tomllib
from pathlib import Path
from typing import Any

#: Bytes of the largest text file read: a scenario file is a few kB; anything this big is not one.
MAX_FILE_BYTES = 1_000_000


class TextError(ValueError):
    """Text input that is not text of the expected kind: one line naming the file."""


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxtuple, _SHORT.maxdict = 2, 4, 4, 3
_SHORT.maxstring = _SHORT.maxother = _SHORT.maxlong = 40


def show(value: Any) -> str:
    """A short one-line rendering of a (user's) value for a refusal (strings quoted).

    Parameters
    ----------
    value : object
        Anything a user gave.

    Returns
    -------
    str
        One printable line, shortened.
    """
    try:
        return _SHORT.repr(value)
    except Exception:  # e.g. an integer too long for str()
        return f"<a {type(value).__name__} too long to show>"


def name(text: str) -> str:
    """A file name or key as given when it is short printable text, else :func:`show`.

    Parameters
    ----------
    text : str
        The name.

    Returns
    -------
    str
        What a refusal prints for it.
    """
    ok = isinstance(text, str) and 0 < len(text) <= 60 and text.isprintable()
    return text if ok else show(text)


def read_text(path: Path | Any, what: str = "scenario file (TOML)") -> str:
    """The text of ``path``, refused in one line unless it is a readable regular file of
    at most :data:`MAX_FILE_BYTES` of UTF-8 without NUL characters (a leading BOM is
    dropped).

    Parameters
    ----------
    path : path-like or importlib resource
        The file.
    what : str, optional
        What the file is, for the refusal.

    Returns
    -------
    str
        The text (:class:`TextError`, one line, for anything else).
    """
    shown, expected = name(str(path)), f"expected a {what}"
    try:
        if not path.is_file():
            why = "is a folder" if path.is_dir() else (
                "does not exist" if not path.exists() else "is not a regular file")
            raise TextError(f"{shown}: {why}; {expected}")
        with path.open("rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except TextError:
        raise
    except OSError as exc:
        raise TextError(f"{shown}: cannot be read ({exc.strerror or exc})") from None
    except ValueError as exc:  # e.g. a NUL byte in the path
        raise TextError(f"{shown}: not a usable path ({exc})") from None
    if len(data) > MAX_FILE_BYTES:
        raise TextError(f"{shown}: larger than {MAX_FILE_BYTES:,} bytes; {expected}")
    if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        raise TextError(f"{shown}: UTF-16 text; {expected} saved as UTF-8")
    try:
        text = data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        raise TextError(f"{shown}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                        f"{exc.start}); {expected} saved as UTF-8") from None
    if "\0" in text:
        raise TextError(f"{shown}: contains a NUL character at offset {text.index(chr(0))}; "
                        f"{expected}")
    return text


def read_toml(path: Path | Any, what: str = "scenario file (TOML)") -> dict:
    """The TOML table of the text of ``path`` (:func:`read_text`), or one line on why not.

    Parameters
    ----------
    path : path-like or importlib resource
        The file.
    what : str, optional
        What the file is, for the refusal.

    Returns
    -------
    dict
        The parsed table (:class:`TextError`, one line, if it is not TOML).
    """
    fname = name(getattr(path, "name", str(path)))
    text = read_text(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        why = " ".join(str(exc).split())
    except RecursionError:
        why = "nested too deeply"
    except ValueError as exc:  # e.g. an integer literal with thousands of digits
        why = str(exc).split(";")[0][:120]
    raise TextError(f"{fname}: not valid TOML ({why})")
