"""Checks at the boundary: is an input path a readable, non-empty file (or folder), and can an
output go where it was asked to? Each problem is an InputError of one line that names the path,
raised before any reading or work starts. No heavy imports: the config loader uses these too.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import InputError


def check_input_file(path: str | os.PathLike, what: str = "a file", *, allow_empty: bool = False) -> Path:
    """``path`` exists, is not a folder, can be opened for reading and (unless ``allow_empty``)
    is not empty. ``what`` completes "is a directory, not ...". Pipes and devices pass unopened.
    The open is a real one, so it also holds for root without CAP_DAC_OVERRIDE, ACLs and the like."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except NotADirectoryError:
        raise InputError(f"{p}: no such file (a parent of it is a file)") from None
    except PermissionError:
        raise InputError(f"{p}: permission denied (a parent folder cannot be searched)") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{p}: is a directory, not {what}")
    if not stat.S_ISREG(st.st_mode):
        return p  # a pipe or a device: opening it here could consume or block; the reader reports
    try:
        with open(p, "rb"):
            pass
    except PermissionError:
        raise InputError(f"{p}: permission denied") from None
    except OSError as e:
        raise InputError(f"{p}: cannot be opened ({e.strerror or e})") from None
    if not allow_empty and st.st_size == 0:
        raise InputError(f"{p}: empty file (0 bytes)")
    return p


def check_input_folder(path: str | os.PathLike, what: str = "a folder") -> Path:
    """``path`` exists, is a folder and its entries can be listed and opened."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such folder")
    if not p.is_dir():
        raise InputError(f"{p}: not {what} (it is a file)")
    try:
        os.listdir(p)
    except PermissionError:
        raise InputError(f"{p}: permission denied") from None
    if not os.access(p, os.X_OK):
        raise InputError(f"{p}: permission denied (the folder cannot be searched)")
    return p


def _existing_ancestor(p: Path) -> Path | None:
    """The nearest parent of ``p`` that exists (None if none does)."""
    for parent in p.absolute().parents:
        if parent.exists():
            return parent
    return None


def _check_parent(p: Path) -> None:
    parent = _existing_ancestor(p)
    if parent is not None and not parent.is_dir():
        shown = parent if p.is_absolute() else Path(os.path.relpath(parent))
        raise InputError(f"{shown}: is a file, so {p} cannot be created below it")


def check_output_file(path: str | os.PathLike) -> Path:
    """An output file may replace a file, never a folder, and its parent must be (or become) a folder."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a directory; give the output file's name")
    _check_parent(p)
    return p


def check_output_folder(path: str | os.PathLike, kind: str | None = None, *, overwrite: bool = False) -> Path:
    """An output folder is never a file, and its parent must be (or become) a folder. With a
    ``kind`` (a folder tagbert replaces whole), the rule of :func:`tagbert.io.check_replaceable`:
    only a missing or empty folder or tagbert's own output of that kind, unless ``overwrite``.
    Without one (``prepare``'s run folder, ``eval -o``) files that are not tagbert's are kept."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{p}: is a file, not a folder; give a folder for the output")
    _check_parent(p)
    if kind is not None:
        from .io import check_replaceable

        check_replaceable(p, kind, overwrite=overwrite)
    return p
