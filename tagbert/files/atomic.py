"""Writing outputs so that no reader ever sees half of one: a temporary sibling replaces the
destination in one rename (:func:`atomic_path`, :func:`write_text`, :func:`save_figure`), and
private working folders that are removed on every exit (:func:`scratch_dir`)."""
from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import re
import shutil
import sys
import tempfile
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path

from .rules import check_replaceable, check_special_output, marker_name, shown_path
from .write_errors import os_error_of, output_error

@contextlib.contextmanager
def atomic_path(dest: str | os.PathLike, *, is_dir: bool = False, kind: str | None = None,
                overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``dest``; on success it replaces ``dest`` in one rename.

    On any exception (KeyboardInterrupt included) the temporary file or folder is removed and
    ``dest`` is left as it was (the old complete output, or nothing) — a later stage never reads
    a half-written file. A folder replaces an old one in one atomic exchange where the OS has it
    (Linux ``renameat2``); elsewhere the old folder is moved aside, the new one moved in, and the
    old one moved back if that second rename fails. Temporary names are hidden siblings,
    ``.NAME.PID.XXXXXXXX.tmp`` / ``.old``, that no reader opens; leftovers of a killed process are
    removed by the next successful write of the same ``dest``. The result gets the usual
    permissions (``0o666`` / ``0o777`` less the umask), not the private ones of a temporary file.

    A folder with a ``kind`` follows :func:`check_replaceable` (checked before the work starts)
    and gets its marker file. ``dest`` is never a symbolic link, a FIFO or a device. An error
    about the temporary entry (a full disk, however the library says it; no permission) is raised
    as an OutputError naming ``dest``.
    """
    dest = check_special_output(dest)
    if is_dir and kind is not None:
        check_replaceable(dest, kind, overwrite=overwrite)
    _check_utf8_folder(dest)
    tmp = _temporary_sibling(dest, is_dir)
    with _LOCK:
        _IN_PROGRESS.add(str(tmp))
    try:
        try:
            yield tmp
            if is_dir and kind is not None:
                (tmp / marker_name(kind)).write_text(f"tagbert {kind} folder\n", encoding="utf-8")
            _put_in_place(tmp, dest, is_dir)
        except Exception as e:  # noqa: BLE001  (faiss, tokenizers and numpy report a full disk their own way)
            os_error = os_error_of(e, tmp)  # before the removal: a full disk is still full
            _remove(tmp)
            err = output_error(dest, os_error, tmp) if os_error is not None else e
            if err is e or err is os_error:
                raise
            raise err from e
        except BaseException:
            _remove(tmp)
            raise
    finally:
        with _LOCK:
            _IN_PROGRESS.discard(str(tmp))
    _remove_stale_siblings(dest)


def _temporary_sibling(dest: Path, is_dir: bool) -> Path:
    """A new empty file or folder ``.NAME.PID.XXXXXXXX.tmp`` beside ``dest`` (its parent made)."""
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise output_error(dest, e, None) from e
    prefix = f"{_head(dest)}.{os.getpid()}."
    try:
        if is_dir:
            return Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=dest.parent))
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=dest.parent)
        os.close(fd)
        return Path(name)
    except OSError as e:
        raise output_error(dest, e, None) from e


def _check_utf8_folder(dest: Path) -> None:
    """The Parquet, faiss and tokenizer writers take a path as UTF-8 text: an output in a folder
    whose path is not valid UTF-8 is refused in one line (a name that is not is fine: its
    temporary name leaves those bytes out)."""
    from ..errors import InputError

    try:
        os.fsencode(dest.parent).decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{shown_path(dest)}: the folder's path is not valid UTF-8, which the file "
                         f"writers cannot take; choose another folder") from None


def _put_in_place(tmp: Path, dest: Path, is_dir: bool) -> None:
    """The finished ``tmp`` becomes ``dest``, with the usual mode, in one rename or exchange."""
    _set_default_mode(tmp, is_dir)
    if is_dir and (dest.exists() or dest.is_symlink()):
        if _exchange(tmp, dest):  # tmp now holds the old folder
            _remove(tmp)
        else:
            _replace_dir(tmp, dest)
    else:
        os.replace(tmp, dest)


_SCRATCH = re.compile(r"-(\d+)-[A-Za-z0-9_]+")  # after the prefix: -PID-XXXXXXXX


@contextlib.contextmanager
def scratch_dir(prefix: str, parent: str | os.PathLike | None = None) -> Iterator[Path]:
    """A private working folder ``PREFIX-PID-XXXXXXXX`` in ``parent`` (default: the system's
    temporary folder), removed on every exit; the ones that killed runs left there (their process
    is gone) are removed first."""
    root = Path(parent) if parent is not None else Path(tempfile.gettempdir())
    root.mkdir(parents=True, exist_ok=True)
    try:
        for p in root.iterdir():
            m = _SCRATCH.fullmatch(p.name[len(prefix):]) if p.name.startswith(prefix) else None
            if m is not None and int(m.group(1)) != os.getpid() and not _pid_alive(int(m.group(1))):
                _remove(p)
    except OSError:
        pass
    tmp = Path(tempfile.mkdtemp(prefix=f"{prefix}-{os.getpid()}-", dir=root))
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_text(dest: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``dest`` atomically: the old file or the new one, never half."""
    with atomic_path(dest) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(dest)


def save_figure(fig, dest: str | os.PathLike, **savefig_kwargs) -> Path:
    """Save a matplotlib figure as a PNG at ``dest`` atomically."""
    with atomic_path(dest) as tmp:
        fig.savefig(tmp, format="png", **savefig_kwargs)
    return Path(dest)


_LOCK = threading.Lock()
_IN_PROGRESS: set[str] = set()   # temporary paths this process is writing right now
_STALE = re.compile(r"\.(\d+)\.[A-Za-z0-9_]+\.(?:tmp|old)|\.old-(\d+)")  # after ".NAME"


def _head(dest: Path) -> str:
    """The start of ``dest``'s temporary names: a dot and the name, cut to 120 bytes so that the
    temporary name stays within the 255-byte limit when ``dest``'s own name nearly fills it."""
    return "." + os.fsencode(dest.name)[:120].decode("utf-8", "ignore")  # bytes not UTF-8 left out


def _remove(path: Path) -> None:
    """Remove a file, a link or a folder tree; never raise."""
    try:
        if path.is_symlink() or not path.is_dir():
            path.unlink(missing_ok=True)
        else:
            shutil.rmtree(path, ignore_errors=True)
    except OSError:
        pass


def _umask() -> int:
    try:  # Linux: read it without changing it (os.umask is process-wide, so racy with threads)
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _set_default_mode(path: Path, is_dir: bool) -> None:
    """mkstemp/mkdtemp create 0600/0700 entries; give the output the mode a plain open() would."""
    try:
        if not path.is_symlink():
            os.chmod(path, (0o777 if is_dir else 0o666) & ~_umask())
    except OSError:
        pass
    if is_dir:
        give_default_modes(path)


def give_default_modes(folder: str | os.PathLike) -> None:
    """Every file and folder below ``folder`` gets the mode a plain open() or mkdir() gives
    (``0o666`` / ``0o777`` less the umask): safetensors writes its weights ``0600``, and another
    user could not read a shared model."""
    mask = _umask()
    for root, dirs, files in os.walk(folder):
        for name, mode in [(d, 0o777) for d in dirs] + [(f, 0o666) for f in files]:
            p = os.path.join(root, name)
            try:
                if not os.path.islink(p):
                    os.chmod(p, mode & ~mask)
            except OSError:
                pass


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``).
    False where the OS, the C library or the file system does not offer it (nothing changed)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    renameat2.restype = ctypes.c_int
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.EXDEV):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _replace_dir(tmp: Path, dest: Path) -> None:
    """Without an atomic exchange: old folder aside, new one in; on failure the old one back."""
    old = dest.with_name(f"{_head(dest)}.{os.getpid()}.{uuid.uuid4().hex[:12]}.old")
    os.replace(dest, old)
    try:
        os.replace(tmp, dest)
    except BaseException:
        if not (dest.exists() or dest.is_symlink()):
            os.replace(old, dest)
        raise
    _remove(old)


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return True  # not a real pid: leave it alone
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _remove_stale_siblings(dest: Path) -> None:
    """Remove the temporary entries of ``dest`` that a killed earlier write left behind (its
    process is gone, or it had this process's pid but this process is not writing it)."""
    head = _head(dest)
    try:
        entries = [p for p in dest.parent.iterdir() if p.name.startswith(head)]
    except OSError:
        return
    me = os.getpid()
    for p in entries:
        m = _STALE.fullmatch(p.name[len(head):])
        if m is None:
            continue
        pid = int(m.group(1) or m.group(2))
        with _LOCK:
            busy = str(p) in _IN_PROGRESS
        if busy or (pid != me and _pid_alive(pid)):
            continue
        _remove(p)
