"""May this path be read, and may an output go there? The one home of the rules at the boundary:
an input is a readable, non-empty file (or a listable folder); an output file never replaces a
folder, a symbolic link, a FIFO, a device or one of the command's inputs; an output folder tagbert
replaces whole (a ``kind``: index, pairs, tokenizer, model, onnx, eval, checkpoints) is replaced
only when it is missing, empty or tagbert's own output of that kind, which its marker file
``.tagbert-KIND`` says (never guessed from the names of the files in it). Each problem is an InputError of one line that names the path, raised
before any reading or work starts.
"""
from __future__ import annotations

import os
import stat
from collections.abc import Iterable
from pathlib import Path

from ..errors import InputError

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


def shown_path(path: str | os.PathLike) -> str:
    """A path as an error line shows it: bytes that are not UTF-8 as ``\\xe9``, as ``ls -b`` does."""
    return os.fsencode(path).decode("utf-8", "backslashreplace")


def check_utf8_path(path: str | os.PathLike, what: str = "file") -> Path:
    """Arrow, DuckDB, faiss and libosmium take a path as UTF-8 text: one that is not (a Latin-1
    name such as ``caf\\xe9.parquet``) is refused in one line that says so, before any reading."""
    p = Path(path)
    try:
        os.fsencode(p).decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{shown_path(p)}: the path is not valid UTF-8, which the {what} readers cannot "
                         f"open; rename it") from None
    return p


def check_special_output(dest: str | os.PathLike) -> Path:
    """An output is never a symbolic link (replacing it would leave its target as it was), a
    FIFO, a device or a socket (a reader would hang, or ``/dev/null`` become a file): one
    InputError line naming the path. A missing path, a file or a folder pass."""
    dest = Path(dest)
    try:
        mode = dest.lstat().st_mode
    except OSError:
        return dest  # missing (or not reachable: the writer reports it)
    what = ("a symbolic link" if stat.S_ISLNK(mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(mode) else
            "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else None)
    if what is not None:
        raise InputError(f"{shown_path(dest)}: is {what}, not a plain file or folder; tagbert writes only "
                         f"plain files and folders: give another output path")
    return dest


def check_output_file(path: str | os.PathLike, inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """An output file may replace a plain file, never a folder, a symbolic link, a FIFO or a
    device, nor one of the command's ``inputs`` (by any name: a hard link too); its parent must
    be (or become) a folder."""
    p = check_special_output(path)
    if p.is_dir():
        raise InputError(f"{p}: is a directory; give the output file's name")
    _check_parent(p)
    for source in inputs:
        try:
            same = os.path.samefile(p, source)
        except (OSError, ValueError):
            same = False  # either one is missing: not the same file
        if same:
            shown = "" if str(source) == str(p) else f" ({source})"
            raise InputError(f"{p}: is the input{shown}; writing it would destroy the input: give another output path")
    return p


def check_output_folder(path: str | os.PathLike, kind: str | None = None, *, overwrite: bool = False) -> Path:
    """An output folder is never a file, and its parent must be (or become) a folder. With a
    ``kind`` (a folder tagbert replaces whole), the rule of :func:`check_replaceable`:
    only a missing or empty folder or tagbert's own output of that kind, unless ``overwrite``.
    Without one (``prepare``'s run folder) files that are not tagbert's are kept."""
    p = Path(path)
    if kind is not None:  # replaced whole: never through a symbolic link, a FIFO or a device
        check_special_output(p)
    if p.exists() and not p.is_dir():
        raise InputError(f"{p}: is a file, not a folder; give a folder for the output")
    _check_parent(p)
    if kind is not None:
        check_replaceable(p, kind, overwrite=overwrite)
    return p


MARKER_PREFIX = ".tagbert-"


def marker_name(kind: str) -> str:
    """The marker file that says a folder is tagbert's output of ``kind`` (``.tagbert-index``)."""
    return MARKER_PREFIX + kind


def check_replaceable(dest: str | os.PathLike, kind: str, *, overwrite: bool = False) -> Path:
    """The one rule for every output folder: ``dest`` may be replaced when it is missing, empty,
    or a previous output of the same ``kind`` (its marker file ``.tagbert-KIND`` says so), or
    when the user said ``overwrite``. A file at ``dest`` is never replaced. Anything else is a
    one-line InputError naming the path, raised before any work."""
    dest = check_special_output(dest)
    if not (dest.exists() or dest.is_symlink()):
        return dest
    if not dest.is_dir():
        raise InputError(f"{dest}: is a file, not a folder; give a folder for the output")
    if overwrite:
        return dest
    try:
        entries = os.listdir(dest)
    except OSError as e:
        raise InputError(f"{dest}: cannot list the folder ({e.strerror or e})") from None
    if not entries or marker_name(kind) in entries:  # no guessing from file names: the marker says so
        return dest
    other = sorted(e[len(MARKER_PREFIX):] for e in entries if e.startswith(MARKER_PREFIX))
    what = f"a tagbert {other[0]} folder, not a {kind} folder" if other else \
        f"not empty and not a tagbert {kind} folder ({len(entries)} entr{'y' if len(entries) == 1 else 'ies'})"
    raise InputError(f"{dest}: {what}; tagbert replaces only its own output: choose another path "
                     f"or give --overwrite to replace it")

