"""The tagsets file: one Parquet row per unique tagset, with occurrence counts, the format every
stage after ``tagbert extract`` reads.

Schema (``SCHEMA``), one row per unique tagset (tag order never matters):

* ``keys``, ``values`` -- ``list<string>``: the tags sorted by key, exactly as in the file;
* ``count`` -- ``int64``: objects with this tagset; ``nodes``, ``ways``, ``relations`` split it by type.

Rows are ordered by ``count`` descending, then by the (key, value) tuple ascending, so identical
inputs give identical tables and byte-identical files. The schema metadata records the tagbert
version and the input file names. Every reader checks the schema and each row (equal key and
value lists, no nulls) and reports a damaged file in one line that names it.
"""
from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import pyarrow as pa

from ..files.rules import check_input_file, check_utf8_path
from ..errors import InputError
from ..files.atomic import atomic_path
from ..files.bundled import OSM_SUFFIXES
from ..tags import Tagset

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

# Canonical tagset: tuple of (key, value) sorted by key (by value after that, for files that repeat
# a key). Counts per tagset: [nodes, ways, relations].
Canonical = tuple[tuple[str, str], ...]

def table_metadata(input_names: list[str]) -> dict[bytes, bytes]:
    """The schema metadata of a tagsets file: the tagbert version and the input file names."""
    from ..version import __version__

    return {META_VERSION: __version__.encode(), META_INPUTS: json.dumps(input_names, ensure_ascii=False).encode()}

def tagsets_table(merged: dict[Canonical, list[int]], input_names: list[str]) -> pa.Table:
    rows = sorted(merged.items(), key=lambda kv: (-(kv[1][0] + kv[1][1] + kv[1][2]), kv[0]))
    keys = [[t[0] for t in k] for k, _ in rows]
    values = [[t[1] for t in k] for k, _ in rows]
    n = [c[0] for _, c in rows]
    w = [c[1] for _, c in rows]
    r = [c[2] for _, c in rows]
    total = [a + b + c for a, b, c in zip(n, w, r)]
    schema = SCHEMA.with_metadata(table_metadata(input_names))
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

def write_tagsets(table: pa.Table, path: str | os.PathLike) -> Path:
    """Write a tagsets table to Parquet atomically (temporary name, then one rename)."""
    import pyarrow.parquet as pq

    _check_schema(table.schema, "table to write")
    path = Path(path)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return path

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

    path = check_input_file(check_utf8_path(path, "Parquet"), "a tagsets Parquet file")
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
    return tagsets_table(merged, names)
