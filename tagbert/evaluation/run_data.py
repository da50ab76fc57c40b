"""A run folder as the evaluation reads it: its tagsets, the members of its held-out (validation)
groups, its validation pairs, each tagset's corpus source, and the relevance definition it was
prepared with (:func:`tagbert.synth.run_relevance.run_matcher`)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from ..relevance import KeyMatcher
from ..runs import RunFolder
from ..synth.run_relevance import run_matcher
from ..tags import Tagset, parse, serialize


@dataclass
class RunData:
    tagsets: list[Tagset]
    heldout: list[Tagset]                      # members of validation groups
    validation_pairs: list[dict] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)           # per tagset: real:<file> / synthetic:presets
    heldout_sources: list[str] = field(default_factory=list)   # per held-out tagset


def load_run(run_dir: str | Path, matcher: KeyMatcher | None = None) -> RunData:
    from ..data.corpus import read_sources
    from ..data.tagsets import iter_tagsets, read_tagsets

    run = RunFolder.at(run_dir)
    if not run.root.is_dir():
        raise InputError(f"run folder not found: {run.root}")
    for need in (run.tagsets, run.groups):
        if not need.is_file():
            raise InputError(f"{run.root}: no {need.relative_to(run.root).as_posix()}; run 'tagbert prepare' first")
    validation = run.split_files("validation")  # its shards; none is an InputError naming the folder
    matcher = matcher or run_matcher(run)
    rows = list(zip(iter_tagsets(read_tagsets(run.tagsets)), read_sources(run.tagsets)))
    rows = [(ts, src) for (ts, _), src in rows if len(ts)]
    groups = _read_pairs_table(run.groups, ["relevant", "split"], only=True)
    val = {g["relevant"] for g in groups if g["split"] == "validation"}
    held = []
    for ts, src in rows:
        rel = matcher.relevant_subset(ts)
        if len(rel) and serialize(rel, sort=True) in val:
            held.append((ts, src))
    pairs = [row for f in validation for row in _read_pairs_table(f, ["anchor", "positive", "group_id"])]
    return RunData([ts for ts, _ in rows], [ts for ts, _ in held], pairs,
                   [src for _, src in rows], [src for _, src in held])


def real_part(data: RunData, matcher: KeyMatcher) -> RunData:
    """The run data restricted to real OSM tagsets (sources ``real:*``): the held-out members and
    the validation pairs of their groups. A run without synthetic data is returned as it is."""
    if all(src.startswith("real:") for src in data.sources):
        return data
    tagsets = [ts for ts, src in zip(data.tagsets, data.sources) if src.startswith("real:")]
    held = [(ts, src) for ts, src in zip(data.heldout, data.heldout_sources) if src.startswith("real:")]
    groups = {matcher.relevant_subset(ts).canonical for ts, _ in held}
    pairs = [row for row in data.validation_pairs if matcher.relevant_subset(parse(row["anchor"])).canonical in groups]
    return RunData(tagsets, [ts for ts, _ in held], pairs, ["real"] * len(tagsets), [src for _, src in held])


def _read_pairs_table(path: Path, columns: list[str], *, only: bool = False) -> list[dict]:
    """Rows of a pair-dataset Parquet file that must have ``columns`` (just those if ``only``);
    a file that is not one is a one-line InputError naming it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(path)
        missing = [c for c in columns if c not in pf.schema_arrow.names]
        if missing:
            raise InputError(f"{path}: not a pair-dataset table (missing column{'s' if len(missing) > 1 else ''} "
                             f"{', '.join(missing)}); rebuild it with 'tagbert pairs'")
        return pf.read(columns=columns if only else None).to_pylist()
    except InputError:
        raise
    except (pa.ArrowException, OSError, ValueError) as e:
        raise InputError(f"{path}: not a readable Parquet file [{' '.join(str(e).split())}]") from None
