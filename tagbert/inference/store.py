"""The embedding store: every unique tagset of a dataset embedded once, looked up by tagset.

Unique tagsets repeat across frames and scenes, so a data loader should read their vectors rather
than run the encoder. A store is one Parquet file: ``tagset`` (the canonical, key-sorted text) and
``embedding`` (``fixed_size_list<float32>[dim]``), sorted by ``tagset``, in one uncompressed row
group. ``EmbeddingStore`` reads it through a memory map into Arrow: the vectors are one contiguous
``(n, dim)`` float32 buffer exposed to numpy without a copy, and the first lookup builds a dict
from canonical text to row (about 150 bytes per row: ~150 MB for a million tagsets), so every
later lookup is a hash probe — cheap enough for a data loader that gathers 300 tagsets per frame.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files.atomic import atomic_path
from ..tags import Tagset, serialize


def write_store(path: str | Path, tagsets: Sequence[Tagset], vectors: np.ndarray) -> Path:
    """Write (tagset, vector) rows, deduplicated by canonical tagset and sorted, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    vectors = np.asarray(vectors, dtype=np.float32)
    if vectors.ndim != 2 or len(vectors) != len(tagsets):
        raise InputError(f"{len(tagsets)} tagsets but vectors of shape {vectors.shape}")
    texts = [serialize(t, sort=True) for t in tagsets]
    first = {}
    for i, t in enumerate(texts):
        first.setdefault(t, i)
    order = sorted(first, key=lambda t: t.encode("utf-8"))  # byte order = Arrow's sort order
    rows = np.fromiter((first[t] for t in order), dtype=np.int64, count=len(order))
    dim = vectors.shape[1]
    flat = pa.array(vectors[rows].reshape(-1), type=pa.float32())
    table = pa.table({"tagset": pa.array(order, pa.string()),
                      "embedding": pa.FixedSizeListArray.from_arrays(flat, dim)})
    with atomic_path(path) as tmp:
        # one row group, uncompressed: the embedding column can then be memory-mapped as is
        pq.write_table(table, tmp, row_group_size=max(len(order), 1), compression="none",
                       use_dictionary=["tagset"])
    return Path(path)


class EmbeddingStore:
    """Read-only lookup from tagset to vector. ``store[tagset]`` -> ``(dim,)``;
    ``store.lookup(tagsets)`` -> ``(n, dim)`` (raises KeyError naming a missing tagset);
    ``store.indices(tagsets)`` -> row numbers for gathering from ``store.vectors`` in a loader."""

    def __init__(self, path: str | Path):
        import pyarrow as pa
        import pyarrow.parquet as pq

        p = Path(path)
        if not p.is_file():
            raise InputError(f"embedding store not found: {p}")
        try:
            table = pq.read_table(pa.memory_map(str(p)), memory_map=True)
        except Exception as e:  # noqa: BLE001 - any reader failure means "not a store"
            raise InputError(f"{p}: not a Parquet embedding store ({str(e).splitlines()[0]})") from None
        if table.column_names[:2] != ["tagset", "embedding"]:
            raise InputError(f"{p}: expected columns tagset, embedding; got {table.column_names}")
        emb = table.column("embedding").combine_chunks()
        self.dim = emb.type.list_size
        self.vectors = emb.values.to_numpy(zero_copy_only=False).reshape(-1, self.dim)
        self._texts = table.column("tagset").combine_chunks()
        self._index: dict[str, int] | None = None
        self.path = p

    def __len__(self) -> int:
        return len(self.vectors)

    def _find(self, text: str) -> int:
        if self._index is None:  # built on first lookup: one dict entry per row, O(1) lookups after
            self._index = {t: i for i, t in enumerate(self._texts.to_pylist())}
        return self._index.get(text, -1)

    def indices(self, tagsets: Iterable, *, missing: str = "raise") -> np.ndarray:
        out = []
        for t in tagsets:
            text = serialize(Tagset.coerce(t), sort=True)
            i = self._find(text)
            if i < 0 and missing == "raise":
                raise KeyError(f"tagset not in {self.path.name}: {text}")
            out.append(i)
        return np.asarray(out, dtype=np.int64)

    def lookup(self, tagsets: Iterable) -> np.ndarray:
        return self.vectors[self.indices(tagsets)]

    def __getitem__(self, tagset) -> np.ndarray:
        return self.lookup([tagset])[0]

    def __contains__(self, tagset) -> bool:
        return self.indices([tagset], missing="ignore")[0] >= 0
