"""OSM file(s) -> the tagsets table (:mod:`tagbert.data.tagsets`): one row per unique tagset, with
occurrence counts.

Two readers give the same table. PBF files go through DuckDB by default
(:mod:`tagbert.data.extract_duckdb`: bounded memory, spills to disk). Every other format, and
any PBF DuckDB cannot read, goes through libosmium (pyosmium): it decodes the file in its own
threads and drops every untagged object in C++ (``osmium.filter.EmptyTagFilter``), so Python only
sees tagged nodes, ways and relations; per object, Python builds the key-sorted tuple of (key,
value) pairs and counts it in a dict, so memory grows with the number of unique tagsets, not with
the number of objects. ``merge`` sums per-region extracts out of core.

Bad input (missing, a folder, empty, truncated, corrupt, wrong format, no tagged objects) raises
``InputError`` with one line naming the file; nothing is written then.
"""
from __future__ import annotations

import gc
import os
import time
from collections.abc import Iterable
from itertools import repeat
from pathlib import Path

import pyarrow as pa

from ..files.rules import check_input_file, check_utf8_path
from ..errors import InputError, ResourceError
from ..files.atomic import atomic_path
from ..files.bundled import expand_inputs
from .tagsets import (SCHEMA, Canonical, input_names, iter_tagset_batches, open_tagsets, table_metadata,
                      tagsets_table, write_tagsets)


# The progress bar is updated once per this many tagged objects (a power of two: one AND per object),
# and only appears once a run has taken this many seconds.
_PROGRESS_EVERY = 1 << 16
_PROGRESS_DELAY = 2.0


# -- reading OSM files ----------------------------------------------------------------------------


def _check_input_file(path: Path) -> None:
    """Fail fast, before any reading, on problems that need no parser (missing, a folder,
    unreadable, empty)."""
    check_input_file(check_utf8_path(path, "OSM"), "an OSM file")


def _describe_osmium_error(path: Path, err: BaseException) -> str:
    """Turn a libosmium exception text into one line that names the file and the problem."""
    msg = " ".join(str(err).split()) or type(err).__name__
    low = msg.lower()
    if "could not detect file format" in low:
        problem = "unknown OSM file format (use .osm.pbf, .osm, .osm.bz2, .osm.gz or .opl)"
    elif "unexpected eof" in low:
        problem = "truncated PBF file (it ends in the middle of a data block)"
    elif "blobheader" in low or "blob contains no data" in low or "pbf error" in low:
        problem = "not a valid PBF file (wrong format or corrupt)"
    elif "uncompress" in low or "zlib" in low or "lz4" in low:
        problem = "corrupt PBF data (a data block does not decompress)"
    elif "xml" in low:
        problem = "not valid OSM XML (wrong format, corrupt or truncated)"
    elif "bzip2" in low or "gzip" in low:
        problem = "corrupt or truncated compressed file"
    elif isinstance(err, UnicodeDecodeError):
        problem = "tags are not valid UTF-8"
    else:
        problem = "cannot read OSM data"
    return f"{path}: {problem} [{msg}]"


def _fast_tags(o) -> tuple:
    """An object's tags, sorted, fetched from the C++ object with C-level iteration (map over
    tags_next) instead of the Python TagIterator, which is ~3x slower; each tag is an osmium Tag
    namedtuple (a (key, value) tuple)."""
    c = o._pyosmium_data
    return tuple(sorted(map(c.tags_next, repeat(c.tags_begin(), c.tags_size()))))


def _portable_tags(o) -> tuple:
    """The same through pyosmium's public API only (slower)."""
    return tuple(sorted((t.k, t.v) for t in o.tags))


def _count_file(path: Path, by_type: dict, bar, tags_of=_fast_tags) -> int:
    """Count the tagsets of one file into ``by_type`` (object class -> {canonical: count}), with
    ``tags_of(object)`` giving the canonical tags. Returns the number of tagged objects read."""
    import osmium
    from osmium.filter import EmptyTagFilter

    entities = osmium.osm.NODE | osmium.osm.WAY | osmium.osm.RELATION  # no changesets, no areas
    fp = osmium.FileProcessor(str(path), entities).with_filter(EmptyTagFilter())
    n = 0
    mask = _PROGRESS_EVERY - 1
    try:
        for n, o in enumerate(fp, 1):  # hot loop: one iteration per tagged object
            key = tags_of(o)
            d = by_type[type(o)]
            d[key] = d.get(key, 0) + 1
            if not n & mask:
                bar.update(_PROGRESS_EVERY)
    except (RuntimeError, OSError, ValueError) as e:  # ValueError covers UnicodeDecodeError
        raise InputError(_describe_osmium_error(path, e)) from None
    bar.update(n & mask)
    return n


def _fast_path_available() -> bool:
    """The hot loop reads tags through pyosmium's C++ object (``_pyosmium_data``, pyosmium 4.x);
    check it is still there, else fall back to the public (slower) tag iterator."""
    try:
        from osmium.osm import _osm
        from osmium.osm.types import OSMObject
    except ImportError:
        return False
    if "_pyosmium_data" not in getattr(OSMObject, "__annotations__", {}):
        return False
    return all(hasattr(getattr(_osm, cls, None), a) for cls in ("COSMNode", "COSMWay", "COSMRelation")
               for a in ("tags_begin", "tags_next", "tags_size"))


def _progress_bar(enabled: bool):
    """A bar over tagged objects (their total is unknown until the end). A run that ends or fails
    within ``_PROGRESS_DELAY`` seconds prints no bar at all."""
    from tqdm import tqdm

    return tqdm(total=None, unit=" objects", unit_scale=True, disable=not enabled, mininterval=0.5,
                delay=_PROGRESS_DELAY, dynamic_ncols=True, leave=True)


def _count_inputs(paths: list[Path], progress: bool) -> dict[Canonical, list[int]]:
    import osmium.osm

    counts: dict[type, dict] = {osmium.osm.Node: {}, osmium.osm.Way: {}, osmium.osm.Relation: {}}
    tags_of = _fast_tags if _fast_path_available() else _portable_tags
    bar = _progress_bar(progress)
    gc_was_enabled = gc.isenabled()
    gc.disable()  # the loop makes no reference cycles; the collector's passes cost ~5% of the time
    try:
        for i, path in enumerate(paths, 1):
            bar.set_description(f"[{i}/{len(paths)}] {path.name}" if len(paths) > 1 else path.name,
                                refresh=False)
            if _count_file(path, counts, bar, tags_of) == 0:
                raise InputError(f"{path}: no tagged objects (no node, way or relation has a tag)")
    except BaseException:
        bar.leave = False  # erase the bar: the error message is the only line left on the terminal
        raise
    finally:
        if gc_was_enabled:
            gc.enable()
        bar.close()
    merged: dict[Canonical, list[int]] = {}
    for col, d in enumerate((counts[osmium.osm.Node], counts[osmium.osm.Way], counts[osmium.osm.Relation])):
        for key, c in d.items():
            row = merged.get(key)
            if row is None:
                row = merged[key] = [0, 0, 0]
            row[col] += c
    return merged


# -- building tables ------------------------------------------------------------------------------


# -- public API -----------------------------------------------------------------------------------
READERS = ("auto", "duckdb", "pyosmium")


def extract_tagsets(inputs: Iterable[str | os.PathLike], *, progress: bool = False, reader: str = "auto",
                    threads: int | None = None, memory_limit: str | None = None,
                    temp_directory: str | os.PathLike | None = None, report: dict | None = None) -> pa.Table:
    """Read every input (``bundled`` = the bundled extracts) and count its unique tagsets.

    ``reader``: ``duckdb`` (PBF files only, :mod:`tagbert.data.extract_duckdb`: bounded memory, spills
    to ``temp_directory``), ``pyosmium`` (every OSM format), or ``auto``: DuckDB when every input
    is a PBF file and DuckDB is installed, pyosmium otherwise and whenever DuckDB fails on an
    input (pyosmium's error then names the problem). Both give the same table. ``report``, if
    given, receives ``reader``: the one that produced the table.

    Raises InputError (one line, naming the file) for a missing, empty, truncated, corrupt or
    wrong-format file, or one without any tagged object.
    """
    if reader not in READERS:
        raise InputError(f"unknown reader {reader!r} (one of: {', '.join(READERS)})")
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    paths = expand_inputs(list(inputs))
    if not paths:
        raise InputError("no input files given")
    for p in paths:  # every input checked before the first one is read (a long run fails early)
        _check_input_file(p)
    from .extract_duckdb import check_options

    check_options(memory_limit=memory_limit, temp_directory=temp_directory)  # under every reader
    names = [p.name for p in paths]
    if reader != "pyosmium":
        table = _duckdb_table(paths, names, reader == "duckdb", progress=progress, threads=threads,
                              memory_limit=memory_limit, temp_directory=temp_directory)
        if table is not None:
            if report is not None:
                report["reader"] = "duckdb"
            return table
    merged = _count_inputs(paths, progress)
    if report is not None:
        report["reader"] = "pyosmium"
    return tagsets_table(merged, names)


def _duckdb_table(paths: list[Path], names: list[str], required: bool, **kw) -> pa.Table | None:
    """The DuckDB reader's table, or None where ``auto`` falls back to pyosmium."""
    from . import extract_duckdb as ddb

    not_pbf = [p for p in paths if not p.name.lower().endswith(".pbf")]
    if not_pbf or not ddb.available():
        if required:
            why = (f"{not_pbf[0]}: the DuckDB reader reads .osm.pbf files only" if not_pbf else
                   "the DuckDB reader needs the packages duckdb and duckdb-extension-spatial (pinned in pyproject.toml)")
            raise InputError(why + "; use --reader pyosmium")
        return None
    kw["memory_limit"] = kw.get("memory_limit") or ddb.DEFAULT_MEMORY_LIMIT
    try:
        return ddb.count_tagsets(paths, SCHEMA.with_metadata(table_metadata(names)), **kw)
    except ddb.NoTaggedObjects as e:
        raise InputError(f"{e.args[0]}: no tagged objects (no node, way or relation has a tag)") from None
    except (ddb.DuckDBFailed, ResourceError):
        if required:
            raise
        return None  # pyosmium reads it again and names the problem (or reads what DuckDB could not)


def extract(inputs: Iterable[str | os.PathLike], output: str | os.PathLike, *, progress: bool = True,
            **reader_options) -> dict:
    """``extract_tagsets`` (``reader_options``: its ``reader``, ``threads``, ``memory_limit``,
    ``temp_directory``) then ``write_tagsets``; returns JSON-able stats of the run, with the
    reader that ran."""
    import pyarrow.compute as pc

    t0 = time.perf_counter()
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    paths = expand_inputs(list(inputs))
    used: dict = {}
    table = extract_tagsets(paths, progress=progress, report=used, **reader_options)
    write_tagsets(table, output)
    seconds = time.perf_counter() - t0
    total = {name: int(pc.sum(table.column(name)).as_py() or 0) for name in ("count", "nodes", "ways", "relations")}
    objects = total["count"]
    return {
        "inputs": [str(p) for p in paths],
        "reader": used["reader"],
        "objects": objects,
        "nodes": total["nodes"],
        "ways": total["ways"],
        "relations": total["relations"],
        "unique_tagsets": table.num_rows,
        "output": str(output),
        "seconds": round(seconds, 3),
        "objects_per_second": round(objects / seconds) if seconds > 0 else None,
    }


def merge(parts: Iterable[str | os.PathLike], output: str | os.PathLike, *, threads: int | None = None,
          memory_limit: str | None = None, temp_directory: str | os.PathLike | None = None) -> dict:
    """``tagbert merge``: sum tagsets Parquet files (per-region ``tagbert extract`` outputs) into
    one, out of core in DuckDB (:func:`tagbert.data.extract_duckdb.merge_files`), written atomically.
    Equals extracting every region's file at once, metadata included (input names in part order);
    :func:`merge_tagsets` is the same in memory."""
    t0 = time.perf_counter()
    paths = [Path(p) for p in parts]
    if not paths:
        raise InputError("no parts given")
    from . import extract_duckdb as ddb

    ddb.check_options(memory_limit=memory_limit, temp_directory=temp_directory)
    names: list[str] = []
    for p in paths:  # every part checked (and its input names read) before the merge starts
        names.extend(input_names(open_tagsets(p).schema_arrow.empty_table()))
    for p in paths:  # every row too (a damaged page, a null, unequal lists): the merge writes only valid rows
        for _ in iter_tagset_batches(p, batch_rows=1 << 16):
            pass
    out_schema = SCHEMA.with_metadata(table_metadata(names))

    output = Path(output)
    with atomic_path(output) as tmp:
        counts = ddb.merge_files(paths, tmp, out_schema, threads=threads,
                                 memory_limit=memory_limit or ddb.DEFAULT_MEMORY_LIMIT, temp_directory=temp_directory)
    seconds = time.perf_counter() - t0
    return {"parts": [str(p) for p in paths], **counts, "output": str(output),
            "seconds": round(seconds, 3)}
