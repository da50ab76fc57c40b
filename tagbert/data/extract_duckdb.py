"""The DuckDB reader of ``tagbert extract``: PBF files through DuckDB's spatial extension.

``ST_ReadOSM`` decodes the PBF blocks in DuckDB's threads, and the unique tagsets are counted by a
``GROUP BY`` on the key-sorted tag list inside DuckDB. Its hash aggregate runs under
``memory_limit`` and spills to ``temp_directory`` when the unique tagsets do not fit, so a country
or the planet does not need its unique tagsets in RAM, as the pyosmium reader's Python dict does.

The result is the same table as the pyosmium reader's, value for value and in the same row order
(``tests/test_extract.py`` compares them on every bundled file): canonical tag order by key, then
value; rows by count descending, then by the (key, value) list. Strings compare by code point in
both (DuckDB compares UTF-8 bytes, which orders like code points).

The extension is the DuckDB-signed binary that the PyPI package ``duckdb-extension-spatial`` ships
for the same DuckDB version (both pinned in ``pyproject.toml``). It is loaded from that package's
folder with DuckDB's signature check on; unsigned extensions are never enabled, and nothing is
downloaded. Only ``.osm.pbf`` files take this path (``ST_ReadOSM`` reads nothing else). Under
``--reader auto`` a DuckDB error on the input sends the caller back to the pyosmium reader, whose
messages name the problem; under ``--reader duckdb`` (and in ``merge`` and ``pairs``) every DuckDB
error is one line (:func:`session`), and the options are checked before any work (:func:`check_options`).
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.compute  # noqa: F401  (pa.compute in merge_files)

from ..errors import InputError, ResourceError

__all__ = ["available", "extension_path", "count_tagsets", "merge_files", "DEFAULT_MEMORY_LIMIT", "DuckDBUnavailable", "DuckDBFailed", "NoTaggedObjects", "session",
           "check_options"]

DEFAULT_MEMORY_LIMIT = "2GB"


class DuckDBUnavailable(RuntimeError):
    """DuckDB or its spatial extension is not installed in a usable version."""


class NoTaggedObjects(Exception):
    """A file has no tagged node, way or relation (``args[0]``: its path)."""


def extension_path() -> Path:
    """The signed spatial extension binary shipped by ``duckdb-extension-spatial`` for the installed
    DuckDB version."""
    try:
        import duckdb
        import duckdb_extension_spatial
    except ImportError as e:
        raise DuckDBUnavailable(f"{e.name} is not installed") from None
    version = duckdb.__version__
    path = Path(duckdb_extension_spatial.__file__).parent / "extensions" / f"v{version}" / "spatial.duckdb_extension"
    if not path.is_file():
        raise DuckDBUnavailable(f"duckdb-extension-spatial has no extension for DuckDB {version} "
                                f"(install the pair pinned in pyproject.toml)")
    return path


def available() -> bool:
    try:
        extension_path()
    except DuckDBUnavailable:
        return False
    return True


class DuckDBFailed(InputError):
    """DuckDB could not read the input (corrupt, truncated or of another format): one line."""


def _first_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return " ".join(text[0].split()) if text else type(e).__name__


def check_options(*, memory_limit: str | None = None, temp_directory: str | os.PathLike | None = None) -> None:
    """``--memory-limit`` and ``--temp-dir`` as DuckDB would take them, checked before any work
    (whichever reader runs): a size DuckDB parses, an existing folder where files can be made."""
    if memory_limit is not None:
        try:
            import duckdb
        except ImportError:
            duckdb = None
        if duckdb is not None:
            try:
                duckdb.connect(config={"memory_limit": str(memory_limit)}).close()
            except duckdb.Error as e:
                raise InputError(f"--memory-limit {memory_limit!r}: not a memory size ({_first_line(e)}); "
                                 f"give one such as 2GB or 512MB") from None
    if temp_directory is not None:  # a missing folder is made when needed, below an existing one
        t = Path(temp_directory)
        existing = next((p for p in (t, *t.absolute().parents) if p.exists()), None)
        if existing is not None and not existing.is_dir():
            raise InputError(f"--temp-dir {t}: " + ("is a file, not a folder" if existing == t else
                                                   f"{existing} is a file, so the folder cannot be made"))
        if existing is not None and not os.access(existing, os.W_OK | os.X_OK):
            raise InputError(f"--temp-dir {t}: permission denied (files cannot be made in {existing})")


@contextlib.contextmanager
def session(*, threads: int | None = None, memory_limit: str = DEFAULT_MEMORY_LIMIT,
            temp_directory: str | os.PathLike | None = None, progress: bool = False, spatial: bool = True,
            reading: str | None = None, what: str = "input", threads_option: bool = True):
    """A DuckDB connection under ``memory_limit`` and ``threads`` that spills to a private folder
    in ``temp_directory`` (default: the system's temporary folder), removed on every exit (and
    the ones killed runs left are removed by the next), with the spatial extension loaded (its
    signature checked) when ``spatial``; closed on exit.

    Every DuckDB error becomes one line: out of memory a ResourceError (naming ``--threads`` only
    where the command has it, ``threads_option``), a bad option an InputError, anything else a
    :class:`DuckDBFailed` naming ``reading`` (the input DuckDB reads)."""
    import duckdb

    from ..files.atomic import scratch_dir

    check_options(memory_limit=memory_limit, temp_directory=temp_directory)
    with scratch_dir("tagbert-duckdb", temp_directory) as tmp:
        config = {"threads": threads or os.cpu_count() or 1, "memory_limit": memory_limit,
                  "temp_directory": str(tmp), "allow_unsigned_extensions": False,
                  "autoinstall_known_extensions": False, "autoload_known_extensions": False,
                  "preserve_insertion_order": False}
        ext = extension_path() if spatial else None
        try:
            con = duckdb.connect(config=config)
        except duckdb.Error as e:
            raise InputError(f"DuckDB refused its settings ({_first_line(e)})") from None
        try:
            con.execute(f"SET enable_progress_bar = {'true' if progress else 'false'}")
            if ext is not None:
                con.execute(f"LOAD {sql_string(ext)}")
            yield con
        except duckdb.InterruptException:
            raise KeyboardInterrupt from None  # Ctrl-C: the command's "interrupted", exit 130
        except RuntimeError as e:
            if isinstance(e.__cause__, KeyboardInterrupt):  # Ctrl-C in a query: "Query interrupted"
                raise KeyboardInterrupt from None
            raise
        except duckdb.OutOfMemoryException as e:
            more = " or fewer --threads" if threads_option else ""
            raise ResourceError(f"DuckDB ran out of memory under memory_limit={memory_limit}, "
                                f"threads={config['threads']}; give a larger --memory-limit{more}") from e
        except duckdb.Error as e:
            line = _first_line(e)
            if "temp" in line.lower() and ("directory" in line.lower() or "file" in line.lower()):
                where = temp_directory if temp_directory is not None else tmp.parent
                raise ResourceError(f"DuckDB could not spill to {where} ({line}); give another --temp-dir") from None
            raise DuckDBFailed(f"{reading or 'DuckDB'}: not a readable {what} (DuckDB: {line})") from None
        finally:
            con.close()


def sql_string(value: str | os.PathLike) -> str:
    """``value`` as a quoted SQL string literal (quotes doubled), for paths and options in DuckDB SQL."""
    return "'" + str(value).replace("'", "''") + "'"


def count_tagsets(paths: list[Path], schema: pa.Schema, *, threads: int | None = None,
                  memory_limit: str = DEFAULT_MEMORY_LIMIT, temp_directory: str | os.PathLike | None = None,
                  progress: bool = False) -> pa.Table:
    """The tagsets table (``schema``, rows in the extract's order) of the PBF files ``paths``,
    counted inside DuckDB. Raises :class:`DuckDBFailed` on unreadable input, and
    :class:`DuckDBUnavailable` without DuckDB."""
    reading = str(paths[0]) if len(paths) == 1 else "one of " + ", ".join(str(p) for p in paths)
    with session(threads=threads, memory_limit=memory_limit, temp_directory=temp_directory,
                 progress=progress, reading=reading, what="PBF file") as con:
        for p in paths:  # a file without tagged objects is an error, as in the pyosmium reader
            if con.execute(f"SELECT 1 FROM ST_ReadOSM({sql_string(p)}) WHERE kind IN ('node', 'way', "
                           f"'relation') AND cardinality(tags) > 0 LIMIT 1").fetchone() is None:
                raise NoTaggedObjects(p)
        reads = " UNION ALL ".join(
            f"SELECT kind, tags FROM ST_ReadOSM({sql_string(p)}) "
            f"WHERE kind IN ('node', 'way', 'relation') AND cardinality(tags) > 0" for p in paths)
        query = f"""
            WITH objects AS ({reads}),
            grouped AS (
                SELECT list_sort(map_entries(tags)) AS tagset,
                       count(*) FILTER (WHERE kind = 'node') AS nodes,
                       count(*) FILTER (WHERE kind = 'way') AS ways,
                       count(*) FILTER (WHERE kind = 'relation') AS relations
                FROM objects GROUP BY tagset)
            SELECT list_transform(tagset, t -> t.key) AS keys,
                   list_transform(tagset, t -> t.value) AS "values",
                   (nodes + ways + relations)::BIGINT AS count,
                   nodes::BIGINT AS nodes, ways::BIGINT AS ways, relations::BIGINT AS relations
            FROM grouped ORDER BY count DESC, tagset ASC"""
        table = con.execute(query).to_arrow_table()  # fetch_arrow_table is deprecated in 1.5
    return pa.table([table.column(name).cast(schema.field(name).type) for name in schema.names], schema=schema)


def merge_files(paths: list[Path], out: Path, schema: pa.Schema, *, threads: int | None = None,
                memory_limit: str = DEFAULT_MEMORY_LIMIT, temp_directory: str | os.PathLike | None = None,
                batch_rows: int = 1 << 16) -> dict:
    """Merge tagsets Parquet files (``tagbert extract`` outputs) into ``out`` out of core: DuckDB
    groups by the canonical tag list and sorts in the extract's order under ``memory_limit``
    (spilling to ``temp_directory``), and the rows stream into ``out`` in batches of
    ``batch_rows``, so neither the parts nor the result need to fit in memory. ``schema`` carries
    the output's metadata. Returns the row and object counts."""
    import pyarrow.parquet as pq

    from .tagsets import check_tag_lists

    files = "[" + ", ".join(sql_string(p) for p in paths) + "]"
    query = f"""
        WITH parts AS (
            SELECT list_sort(list_zip(keys, "values")) AS tagset, nodes, ways, relations
            FROM read_parquet({files})),
        grouped AS (
            SELECT tagset, sum(nodes)::BIGINT AS nodes, sum(ways)::BIGINT AS ways,
                   sum(relations)::BIGINT AS relations
            FROM parts GROUP BY tagset)
        SELECT list_transform(tagset, t -> t[1]) AS keys, list_transform(tagset, t -> t[2]) AS "values",
               (nodes + ways + relations)::BIGINT AS count, nodes, ways, relations
        FROM grouped ORDER BY count DESC, tagset ASC"""
    rows = objects = 0
    reading = str(paths[0]) if len(paths) == 1 else "one of " + ", ".join(str(p) for p in paths)
    with session(threads=threads, memory_limit=memory_limit, temp_directory=temp_directory, spatial=False,
                 reading=reading, what="tagsets Parquet") as con:
        reader = con.execute(query).fetch_record_batch(batch_rows)
        with pq.ParquetWriter(out, schema, compression="zstd") as writer:
            for batch in reader:
                table = pa.Table.from_batches([batch])
                table = pa.table([table.column(n).cast(schema.field(n).type) for n in schema.names], schema=schema)
                check_tag_lists(table, out, rows)  # never a row that the readers would refuse
                writer.write_table(table)
                rows += table.num_rows
                objects += pa.compute.sum(table.column("count")).as_py() or 0
    return {"unique_tagsets": rows, "objects": objects}
