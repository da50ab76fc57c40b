"""What ``tagbert embed`` reads and writes: :func:`read_inputs` (tagset arguments, stdin, text or
JSON Lines files, a tagsets Parquet) and :func:`write_embeddings` (json, jsonl, npy, an embedding
store). Each option is checked here, once: :func:`output_format` before any model loads."""
from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from ..errors import InputError, TagParseError
from ..tags import Tagset, parse, parse_json

FORMATS = ("json", "jsonl", "npy", "parquet")


def parse_line(line: str, where: str) -> Tagset:
    """One input line: a JSON object of tags (JSON Lines) or a ``key=value;...`` string."""
    text = line.strip()
    try:
        return parse_json(text) if text.startswith("{") else parse(text)
    except TagParseError as e:
        raise TagParseError(f"{where}: {e}") from None


def read_tagset_lines(path: str | Path) -> Iterator[Tagset]:
    """Tagsets from a file (``-`` is stdin), one per non-blank line; errors name the line."""
    if str(path) == "-":
        data = sys.stdin.buffer.read()
        name = "<stdin>"
    else:
        from ..files.rules import check_input_file

        p = check_input_file(path, "a file of tagsets")
        data, name = p.read_bytes(), str(p)
    if data.startswith(b"\xef\xbb\xbf"):  # a UTF-8 byte order mark (Windows editors) is not part of the first key
        data = data[3:]
    for lineno, raw in enumerate(data.split(b"\n"), 1):
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise InputError(f"{name}:{lineno}: invalid UTF-8 at byte {e.start}") from None
        if line.strip():
            yield parse_line(line, f"{name}:{lineno}")


def read_inputs(tagsets: Iterable[str] = (), path: str | Path | None = None) -> list[Tagset]:
    """The tagsets to embed: the tagset strings (``argument N`` in errors), then those of ``path``:
    every non-empty tagset of a tagsets ``.parquet`` ('tagbert extract'), or one per line of a
    text file (``key=value;...`` or a JSON object; ``-`` is stdin). Neither given: stdin, unless
    it is a terminal."""
    tagsets = list(tagsets)
    if not tagsets and path is None:
        if sys.stdin.isatty():
            raise InputError("give tagsets to embed: tagbert embed \"lanes=2;oneway=yes\" "
                             "(or --input FILE, or - for stdin)")
        path = "-"
    out = [parse_line(t, f"argument {i + 1}") for i, t in enumerate(tagsets)]
    if path is not None and str(path).endswith(".parquet"):
        from ..data.tagsets import iter_tagsets, read_tagsets

        out += [ts for ts, _ in iter_tagsets(read_tagsets(path)) if len(ts)]
    elif path is not None:
        out += list(read_tagset_lines(path))
    return out


def output_format(fmt: str | None, output: str | None) -> str:
    """The format to write (None: parquet for an ``--output`` ending in .parquet, else json),
    after its checks: a known format, and a binary one only into a file."""
    if fmt is None:
        fmt = "parquet" if str(output or "").endswith(".parquet") else "json"
    if fmt not in FORMATS:
        raise InputError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if fmt in ("npy", "parquet") and not output:
        raise InputError(f"--format {fmt} writes a binary file: give --output FILE")
    return fmt


def write_embeddings(vectors: np.ndarray, texts: list[str], fmt: str, output: str | None) -> None:
    """json: one JSON array per line; jsonl: {"tagset", "embedding"} per line; npy: a float32
    (n, d) array (needs --output); parquet: an embedding store (needs --output, see store.py)."""
    from ..files.atomic import atomic_path, write_text

    fmt = output_format(fmt, output)
    if fmt == "npy":
        with atomic_path(output) as tmp:
            with open(tmp, "wb") as f:
                np.save(f, vectors.astype(np.float32))
        return
    if fmt == "parquet":
        from .store import write_store

        write_store(output, [parse(t) for t in texts], vectors)
        return
    lines = (json.dumps([round(float(x), 7) for x in v]) if fmt == "json" else
             json.dumps({"tagset": t, "embedding": [round(float(x), 7) for x in v]}, ensure_ascii=False)
             for t, v in zip(texts, vectors))
    if output:
        write_text(output, "".join(line + "\n" for line in lines))
    else:
        for line in lines:
            sys.stdout.write(line + "\n")
