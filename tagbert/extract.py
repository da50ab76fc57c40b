"""OSM file(s) -> one Parquet row per unique tagset, with occurrence counts.

Reading is libosmium's (through pyosmium): it decodes the file in its own threads and drops every
untagged object in C++ (``osmium.filter.EmptyTagFilter``), so Python only sees tagged nodes, ways
and relations. Per object, Python builds the key-sorted tuple of (key, value) pairs and counts it
in a dict; memory grows with the number of unique tagsets, not with the number of objects.

Output schema (see ``SCHEMA``), one row per unique tagset (tag order never matters):

* ``keys``, ``values`` -- ``list<string>``: the tags sorted by key, exactly as in the file;
* ``count`` -- ``int64``: objects with this tagset; ``nodes``, ``ways``, ``relations`` split it by type.

Rows are ordered by ``count`` descending, then by the (key, value) tuple ascending, so identical
inputs give identical tables and byte-identical files. ``merge_tagsets`` of per-file extracts
equals the extract of all the files at once.

Bad input (missing, a folder, empty, truncated, corrupt, wrong format, no tagged objects) raises
``InputError`` with one line naming the file; nothing is written then.
"""
from __future__ import annotations

import gc
import json
import os
import time
from collections.abc import Iterable, Iterator
from itertools import repeat
from pathlib import Path

import pyarrow as pa

from .checks import check_input_file
from .errors import InputError, ResourceError
from .io import atomic_path, expand_inputs
from .tags import Tagset

COLUMNS = ("keys", "values", "count", "nodes", "ways", "relations")
SCHEMA = pa.schema([
    pa.field("keys", pa.list_(pa.string())),
    pa.field("values", pa.list_(pa.string())),
    pa.field("count", pa.int64()),
    pa.field("nodes", pa.int64()),
    pa.field("ways", pa.int64()),
    pa.field("relations", pa.int64()),
])
META_VERSION = b"tagbert.version"
META_INPUTS = b"tagbert.inputs"

# The progress bar is updated once per this many tagged objects (a power of two: one AND per object),
# and only appears once a run has taken this many seconds.
_PROGRESS_EVERY = 1 << 16
_PROGRESS_DELAY = 2.0

# Canonical tagset: tuple of (key, value) sorted by key (by value after that, for files that repeat
# a key). Counts per tagset: [nodes, ways, relations].
Canonical = tuple[tuple[str, str], ...]


# -- reading OSM files ----------------------------------------------------------------------------
# Names libosmium reads as OSM data (see _describe_osmium_error); a tagsets Parquet never has them.
OSM_SUFFIXES = (".pbf", ".osm", ".osm.bz2", ".osm.gz", ".opl", ".o5m", ".osc", ".osc.gz", ".osc.bz2")


def _check_input_file(path: Path) -> None:
    """Fail fast, before any reading, on problems that need no parser (missing, a folder,
    unreadable, empty)."""
    check_input_file(path, "an OSM file")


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
def _metadata(input_names: list[str]) -> dict[bytes, bytes]:
    from . import __version__

    return {META_VERSION: __version__.encode(), META_INPUTS: json.dumps(input_names, ensure_ascii=False).encode()}


def _table(merged: dict[Canonical, list[int]], input_names: list[str]) -> pa.Table:
    rows = sorted(merged.items(), key=lambda kv: (-(kv[1][0] + kv[1][1] + kv[1][2]), kv[0]))
    keys = [[t[0] for t in k] for k, _ in rows]
    values = [[t[1] for t in k] for k, _ in rows]
    n = [c[0] for _, c in rows]
    w = [c[1] for _, c in rows]
    r = [c[2] for _, c in rows]
    total = [a + b + c for a, b, c in zip(n, w, r)]
    schema = SCHEMA.with_metadata(_metadata(input_names))
    return pa.table([pa.array(keys, SCHEMA.field("keys").type), pa.array(values, SCHEMA.field("values").type),
                     pa.array(total, pa.int64()), pa.array(n, pa.int64()), pa.array(w, pa.int64()),
                     pa.array(r, pa.int64())], schema=schema)


def input_names(table: pa.Table) -> list[str]:
    """The input file names recorded in a tagsets table's metadata ([] when there are none)."""
    raw = (table.schema.metadata or {}).get(META_INPUTS)
    if raw is None:
        return []
    try:
        names = json.loads(raw.decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        return []
    return [str(x) for x in names] if isinstance(names, list) else []


# -- public API -----------------------------------------------------------------------------------
READERS = ("auto", "duckdb", "pyosmium")


def extract_tagsets(inputs: Iterable[str | os.PathLike], *, progress: bool = False, reader: str = "auto",
                    threads: int | None = None, memory_limit: str | None = None,
                    temp_directory: str | os.PathLike | None = None, report: dict | None = None) -> pa.Table:
    """Read every input (``bundled`` = the bundled extracts) and count its unique tagsets.

    ``reader``: ``duckdb`` (PBF files only, :mod:`tagbert.extract_duckdb`: bounded memory, spills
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
    return _table(merged, names)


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
        return ddb.count_tagsets(paths, SCHEMA.with_metadata(_metadata(names)), **kw)
    except ddb.NoTaggedObjects as e:
        raise InputError(f"{e.args[0]}: no tagged objects (no node, way or relation has a tag)") from None
    except (ddb.DuckDBFailed, ResourceError):
        if required:
            raise
        return None  # pyosmium reads it again and names the problem (or reads what DuckDB could not)


def write_tagsets(table: pa.Table, path: str | os.PathLike) -> Path:
    """Write a tagsets table to Parquet atomically (temporary name, then one rename)."""
    import pyarrow.parquet as pq

    _check_schema(table.schema, "table to write")
    path = Path(path)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return path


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


def _is_string_list(t: pa.DataType) -> bool:
    return (pa.types.is_list(t) or pa.types.is_large_list(t)) and (
        pa.types.is_string(t.value_type) or pa.types.is_large_string(t.value_type))


def _check_schema(schema: pa.Schema, path: str | Path) -> None:
    """InputError unless the six tagsets columns are there with usable types."""
    missing = [c for c in COLUMNS if c not in schema.names]
    if missing:
        raise InputError(f"{path}: not a tagsets table (missing column{'s' if len(missing) > 1 else ''} "
                         f"{', '.join(missing)}; expected {', '.join(COLUMNS)})")
    for name in ("keys", "values"):
        if not _is_string_list(schema.field(name).type):
            raise InputError(f"{path}: column {name!r} is {schema.field(name).type}, expected list<string>")
    for name in ("count", "nodes", "ways", "relations"):
        if not pa.types.is_integer(schema.field(name).type):
            raise InputError(f"{path}: column {name!r} is {schema.field(name).type}, expected int64")


def open_tagsets(path: str | os.PathLike):
    """The ``pyarrow.parquet.ParquetFile`` of a tagsets Parquet whose schema has the six columns
    with usable types; every problem is a one-line InputError naming the file."""
    import pyarrow.parquet as pq

    path = check_input_file(path, "a tagsets Parquet file")
    try:
        pf = pq.ParquetFile(path)
        _check_schema(pf.schema_arrow, path)
    except InputError:
        raise
    except (pa.ArrowException, OSError, ValueError) as e:
        raise _unreadable(path, e) from None
    return pf


def _unreadable(path: Path, e: BaseException) -> InputError:
    if path.name.lower().endswith(OSM_SUFFIXES):
        return InputError(f"{path}: an OSM file, not a tagsets Parquet; make one with "
                          f"'tagbert extract {path} -o tagsets.parquet'")
    return InputError(f"{path}: not a readable Parquet file [{' '.join(str(e).split())}]")


def _first(mask) -> int:
    """The index of the first true value of a boolean array (-1 for none)."""
    import pyarrow.compute as pc

    return int(pc.index(mask, True).as_py())


def check_tag_lists(table: pa.Table, path: str | Path, first_row: int = 0) -> None:
    """The one check of tagset rows, for every reader of tagsets: every ``keys`` and ``values``
    list is there and has as many elements as the other, and no element is missing. Vectorised
    (a few passes over the lists' lengths and validity bits). The error names ``path`` and the
    first bad row (counted from 1; ``first_row`` rows come before ``table``)."""
    import pyarrow.compute as pc

    keys, values = table.column("keys"), table.column("values")
    if not table.num_rows:
        return
    problems = []
    for name, col in (("keys", keys), ("values", values)):
        if col.null_count:
            problems.append((_first(pc.is_null(col)), f"has no {name} list (null)"))
    nk, nv = pc.list_value_length(keys), pc.list_value_length(values)
    differ = pc.fill_null(pc.not_equal(nk, nv), False)
    if pc.any(differ).as_py():
        problems.append((_first(differ), "has a different number of keys and values"))
    for name, col in (("keys", keys), ("values", values)):
        flat = pc.list_flatten(col)
        if flat.null_count:
            parents = pc.list_parent_indices(col)
            at = _first(pc.is_null(flat))
            problems.append((int(parents[at].as_py()), f"has a missing (null) {name[:-1]}"))
    if problems:
        row, what = min(problems)
        raise InputError(f"{path}: row {first_row + row + 1} {what}; not a valid tagsets table")


def _checked(table: pa.Table, path: Path, first_row: int = 0) -> pa.Table:
    """``table`` (the six columns, or a part of the file's rows starting at ``first_row``) cast
    to the tagsets schema, after the value checks: no missing values (no list element either),
    as many keys as values (:func:`check_tag_lists`), count = nodes + ways + relations."""
    import pyarrow.compute as pc

    meta = table.schema.metadata
    try:
        table = table.cast(SCHEMA.with_metadata(meta) if meta else SCHEMA)
    except (pa.ArrowException, ValueError) as e:
        raise InputError(f"{path}: columns cannot be read as the tagsets schema [{e}]") from None
    check_tag_lists(table, path, first_row)
    for name in COLUMNS[2:]:
        if table.column(name).null_count:
            raise InputError(f"{path}: column {name!r} has missing values "
                             f"(row {first_row + _first(pc.is_null(table.column(name))) + 1})")
    if table.num_rows:
        by_type = pc.add(pc.add(table.column("nodes"), table.column("ways")), table.column("relations"))
        if not pc.all(pc.equal(table.column("count"), by_type)).as_py():
            raise InputError(f"{path}: a row's count is not nodes + ways + relations")
    return table


def read_tagsets(path: str | os.PathLike) -> pa.Table:
    """Read and validate a tagsets Parquet (from ``extract``). Returns the six columns in the
    canonical schema (compatible types such as large_string are cast) with the file's metadata."""
    pf = open_tagsets(path)
    path = Path(path)
    try:
        table = pf.read(columns=list(COLUMNS))
    except (pa.ArrowException, OSError, ValueError) as e:
        raise _unreadable(path, e) from None
    return _checked(table, path)


def iter_tagset_batches(path: str | os.PathLike, *, batch_rows: int = 1 << 15,
                        extra: Iterable[str] = ()) -> Iterator[pa.Table]:
    """The rows of a tagsets Parquet in tables of at most ``batch_rows`` rows, in file order, each
    checked as :func:`read_tagsets` checks the whole file (so memory is bounded by the batch, not
    the file); ``extra`` columns (``source``) come after the six, uncast."""
    pf = open_tagsets(path)
    path = Path(path)
    extra = [c for c in extra if c in pf.schema_arrow.names]
    row = 0
    try:
        for batch in pf.iter_batches(batch_size=batch_rows, columns=list(COLUMNS) + extra):
            table = pa.Table.from_batches([batch])
            checked = _checked(table.select(list(COLUMNS)), path, row)
            row += table.num_rows
            for name in extra:
                checked = checked.append_column(name, table.column(name))
            yield checked
    except (pa.ArrowException, OSError) as e:
        raise _unreadable(path, e) from None


def iter_tagsets(table: pa.Table) -> Iterator[tuple[Tagset, int]]:
    """Yield ``(Tagset.from_osm(keys, values), count)`` for every row, in table order."""
    for batch in table.select(["keys", "values", "count"]).to_batches():
        keys, values, counts = (batch.column(i).to_pylist() for i in range(3))
        for k, v, c in zip(keys, values, counts):
            yield Tagset.from_osm(k, v), c


def merge_tagsets(tables: Iterable[pa.Table]) -> pa.Table:
    """Sum the counts of several tagsets tables, grouped by tagset (as a set of tags).

    ``merge_tagsets([extract_tagsets([a]), extract_tagsets([b])])`` equals
    ``extract_tagsets([a, b])``, metadata included. In memory: fine for the unique tagsets of
    many regions; for a planet's worth of per-region files see docs/extract.md (DuckDB).
    """
    merged: dict[Canonical, list[int]] = {}
    names: list[str] = []
    for t in tables:
        _check_schema(t.schema, "table to merge")
        names.extend(input_names(t))
        for batch in t.select(list(COLUMNS)).to_batches():
            ks, vs, _, ns, ws, rs = (batch.column(i).to_pylist() for i in range(6))
            for k, v, n, w, r in zip(ks, vs, ns, ws, rs):
                key = tuple(sorted(zip(k, v)))
                row = merged.get(key)
                if row is None:
                    merged[key] = [n, w, r]
                else:
                    row[0] += n
                    row[1] += w
                    row[2] += r
    return _table(merged, names)


def merge(parts: Iterable[str | os.PathLike], output: str | os.PathLike, *, threads: int | None = None,
          memory_limit: str | None = None, temp_directory: str | os.PathLike | None = None) -> dict:
    """``tagbert merge``: sum tagsets Parquet files (per-region ``tagbert extract`` outputs) into
    one, out of core in DuckDB (:func:`tagbert.extract_duckdb.merge_files`), written atomically.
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
    out_schema = SCHEMA.with_metadata(_metadata(names))

    output = Path(output)
    with atomic_path(output) as tmp:
        counts = ddb.merge_files(paths, tmp, out_schema, threads=threads,
                                 memory_limit=memory_limit or ddb.DEFAULT_MEMORY_LIMIT, temp_directory=temp_directory)
    seconds = time.perf_counter() - t0
    return {"parts": [str(p) for p in paths], **counts, "output": str(output),
            "seconds": round(seconds, 3)}
