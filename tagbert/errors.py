"""The project's error types. The CLI turns every TagbertError into one line and a non-zero exit."""
from __future__ import annotations


class TagbertError(Exception):
    """Base class for every error tagbert reports to a user (bad input, bad config, missing file)."""

    exit_code = 2


class TagParseError(TagbertError, ValueError):
    """A tagset string or object is not a valid tagset (see `tagbert.tags` for the format)."""


class InputError(TagbertError):
    """An input file is missing, unreadable, empty, corrupt or of the wrong format."""


class OutputError(TagbertError, OSError):
    """An output cannot be written where it was asked to (no permission, a full disk); an OSError
    too, so that callers that catch the operating system's error still do."""


class UsageError(TagbertError, ValueError):
    """A Python API call with an argument of the wrong kind or out of range (``tagbert.embed(None)``,
    ``batch_size=0``); a ValueError too, which such calls raised before."""


class ConfigError(TagbertError):
    """A run config has unknown keys, wrong types or impossible values."""


class ResourceError(TagbertError):
    """A limit the user can raise (DuckDB's memory limit) was too small for the work."""


def shown(value, limit: int = 80) -> str:
    """``repr(value)`` for an error line, cut to about ``limit`` characters; a nested value is
    never expanded whole (reprlib stops after a few items and levels)."""
    import reprlib

    r = reprlib.Repr()
    r.maxstring = r.maxother = r.maxlong = limit
    r.maxlist = r.maxtuple = r.maxdict = r.maxset = r.maxfrozenset = r.maxdeque = r.maxarray = 6
    r.maxlevel = 3
    text = r.repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def error_line(e: BaseException) -> str:
    """One line for an error a user can fix: a TagbertError's message; for an OSError the path
    and the reason (``X: permission denied``), never a multi-line library text."""
    if isinstance(e, OSError) and e.filename is not None and e.strerror:
        where = f"{e.filename}" + (f" -> {e.filename2}" if e.filename2 is not None else "")
        text = f"{where}: {e.strerror[:1].lower()}{e.strerror[1:]}"
    else:
        text = str(e) or type(e).__name__
    return " ".join(text.split())
