"""What went wrong while an output was written: the operating system's error behind a library's
own exception (a full disk as faiss, numpy or tokenizers report it), and the one line that names
the output (:func:`output_error`)."""
from __future__ import annotations

import errno
import os
import re
from pathlib import Path

from .rules import shown_path

# errors of writing an output (not of reading an input) even when the library names no file
WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG}
_RUST_OS_ERROR = re.compile(r"\(os error (\d+)\)")  # how Rust's std::io::Error ends (tokenizers)


def os_error_of(e: Exception, tmp: Path) -> OSError | None:
    """The operating system's error behind ``e``, raised while writing below ``tmp``: an OSError
    with an errno is itself; a Rust ``(os error 28)`` is that errno; any other failure while the
    file system holding ``tmp`` has no free block left is ENOSPC (faiss and numpy report a full
    disk as a short write, without an errno). None when it is not the system's (a TagbertError)."""
    from ..errors import TagbertError

    if isinstance(e, TagbertError):
        return None
    if isinstance(e, OSError) and e.errno is not None:
        return e
    m = _RUST_OS_ERROR.search(str(e))
    if m is not None:
        return OSError(int(m.group(1)), os.strerror(int(m.group(1))))
    try:
        full = os.statvfs(tmp.parent).f_bavail == 0
    except (OSError, AttributeError):  # no statvfs (Windows)
        full = False
    if full:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return e if isinstance(e, OSError) else None


def output_error(dest: Path, e: OSError, tmp: Path | None) -> OSError | BaseException:
    """``e`` as an OutputError naming ``dest`` when it is about writing ``dest`` (its temporary
    entry, its parent, or a full disk), else ``e`` itself (an input's error keeps its own name)."""
    from ..errors import OutputError

    name = str(e.filename) if e.filename is not None else None
    ours = name is None and (e.errno in WRITE_ERRNOS or tmp is None)
    if name is not None:
        ours = tmp is not None and (name == str(tmp) or name.startswith(str(tmp) + os.sep))
        ours = ours or tmp is None or name == str(dest) or (e.errno in WRITE_ERRNOS)
    if not ours:
        return e
    # the system's words for a full disk, not a library's ("error writing bytes to file. Detail: ...")
    reason = os.strerror(e.errno) if e.errno in WRITE_ERRNOS else e.strerror or str(e)
    return OutputError(f"{shown_path(dest)}: cannot write the output ({reason[:1].lower()}{reason[1:]})")
