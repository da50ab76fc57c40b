"""Parquet writers of the pair stage: rows appended as column lists in chunks of any size are
written in row groups of a fixed size (and, for the pair shards, in files of a fixed size), so the
bytes depend only on the rows."""
from __future__ import annotations

from pathlib import Path

from ..runs import shard_name  # the pair-file layout lives in runs.py


class _Chunks:
    """Rows appended as column lists in chunks of any size, handed on (:meth:`_emit`) in tables of
    exactly ``chunk_rows`` rows (at :meth:`_close`, the rest), so what is written depends only on
    the rows and ``chunk_rows``, not on how the rows were appended."""

    def __init__(self, schema, chunk_rows: int):
        import pyarrow as pa

        self.schema = pa.schema([pa.field(n, t) for n, t in schema])
        self.chunk_rows, self.pending, self.pending_rows, self.rows, self.chunks = chunk_rows, [], 0, 0, 0

    def add(self, cols: dict[str, list]) -> None:
        import pyarrow as pa

        table = pa.table({f.name: pa.array(cols[f.name], f.type) for f in self.schema}, schema=self.schema)
        if table.num_rows:
            self.pending.append(table)
            self.pending_rows += table.num_rows
            self.rows += table.num_rows
        while self.pending_rows >= self._want():
            self._next(self._want())

    def _want(self) -> int:
        """The size of the next table handed on."""
        return self.chunk_rows

    def _next(self, n: int) -> None:
        import pyarrow as pa

        table = pa.concat_tables(self.pending) if self.pending else self.schema.empty_table()
        rest = table.slice(n)
        self.pending, self.pending_rows = ([rest] if rest.num_rows else []), rest.num_rows
        self._emit(table.slice(0, n).combine_chunks())
        self.chunks += 1

    def _close(self) -> None:
        """Hand on the rest (an empty table when nothing was handed on yet)."""
        if self.pending_rows or not self.chunks:
            self._next(self.pending_rows)

    def _emit(self, table) -> None:
        raise NotImplementedError


class Shards(_Chunks):
    """Rows appended in order, written as ``{split}-00000.parquet``, ... of exactly
    ``shard_rows`` rows each (the last one fewer; one empty shard when there are no rows), each
    through a ``ParquetWriter`` in row groups of ``row_group_rows`` rows (a shard's last row group
    fewer), so that at most one row group is held in memory. A shard of one row group is
    byte-identical to ``pq.write_table`` of its rows."""

    def __init__(self, folder: Path, split: str, schema, shard_rows: int, row_group_rows: int):
        super().__init__(schema, row_group_rows)
        self.folder, self.split, self.files = folder, split, []
        self.shard_rows, self.writer, self.in_shard = shard_rows, None, 0

    def _want(self) -> int:
        return min(self.chunk_rows, self.shard_rows - self.in_shard)

    def _emit(self, table) -> None:
        import pyarrow.parquet as pq

        if self.writer is None:
            name = shard_name(self.split, len(self.files))
            self.writer = pq.ParquetWriter(self.folder / name, self.schema, compression="zstd")
            self.files.append(name)
        self.writer.write_table(table)
        self.in_shard += table.num_rows
        if self.in_shard == self.shard_rows:
            self._end_shard()

    def _end_shard(self) -> None:
        self.writer.close()
        self.writer, self.in_shard = None, 0

    def close(self) -> list[str]:
        self._close()
        if self.writer is not None:
            self._end_shard()
        return self.files


class TableWriter(_Chunks):
    """A Parquet file written by a ``ParquetWriter`` in row groups of ``rows_per_group`` rows
    from column lists appended in chunks; a file of at most one row group is byte-identical to
    ``pq.write_table`` of the whole table."""

    def __init__(self, path: Path, schema, rows_per_group: int = 1 << 20):
        super().__init__(schema, rows_per_group)
        self.path, self.writer = path, None

    def _emit(self, table) -> None:
        import pyarrow.parquet as pq

        if self.writer is None:
            self.writer = pq.ParquetWriter(self.path, self.schema, compression="zstd")
        self.writer.write_table(table)

    def close(self) -> None:
        self._close()
        self.writer.close()
