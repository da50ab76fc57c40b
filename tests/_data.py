"""Shared test data built once per session from the bundled extracts (no network, no downloads)."""
from __future__ import annotations

from pathlib import Path

_CACHE: dict[str, Path] = {}


def bundled_tagsets(tmp_path_factory) -> Path:
    """tagsets.parquet of both bundled extracts, extracted once per test session."""
    if "tagsets" not in _CACHE:
        from tagbert.data.extract import extract

        out = tmp_path_factory.mktemp("bundled") / "tagsets.parquet"
        extract(["bundled"], out, progress=False)
        _CACHE["tagsets"] = out
    return _CACHE["tagsets"]


def bundled_pairs(tmp_path_factory) -> Path:
    """pairs/ of the bundled tagsets with ``PairsConfig(pairs_per_group=4, hard_negatives=True)``,
    built once per session (test_pairs.py reads it; test_scale.py checks its golden digests)."""
    if "pairs" not in _CACHE:
        from tagbert.config import PairsConfig
        from tagbert.data.pairs import build_pairs

        out = tmp_path_factory.mktemp("bundled-pairs") / "pairs"
        build_pairs(bundled_tagsets(tmp_path_factory), out, PairsConfig(pairs_per_group=4, hard_negatives=True))
        _CACHE["pairs"] = out
    return _CACHE["pairs"]


def small_run(folder: Path, tagsets_path: Path, every: int, **pairs) -> Path:
    """A run folder (every ``every``-th bundled tagset in tagsets.parquet, and pairs/ built with
    ``PairsConfig(**pairs)``) small enough for 'tagbert eval' in seconds."""
    import pyarrow.parquet as pq

    from tagbert.config import PairsConfig
    from tagbert.data.pairs import build_pairs

    table = pq.read_table(tagsets_path)
    small = table.take(list(range(0, table.num_rows, every)))
    pq.write_table(small.replace_schema_metadata(table.schema.metadata), folder / "tagsets.parquet")
    build_pairs(folder / "tagsets.parquet", folder / "pairs", PairsConfig(**pairs))
    return folder
