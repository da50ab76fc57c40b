"""Relevant-tag positive pairs: group unique tagsets by their relevant subset, draw (anchor,
positive) pairs per group, split by group into train and validation.

Two tagsets are a positive pair when their relevant subsets are equal and only irrelevant tags
(names, contact data, import IDs) differ. A city extract has mostly one-member groups, so for
those the positive is synthesised by changing only irrelevant tags: some are dropped and others
are transplanted from real tagsets of the same split. Every text is written with its tags in a
fresh random order, so the model learns that order does not matter.

Outputs (a folder): the shards ``train-00000.parquet``, ``train-00001.parquet``, ... and
``validation-00000.parquet``, ... of at most ``pairs.shard_rows`` rows each (columns ``anchor``,
``positive``, [``negative``,] ``group_id``, [``negative_group_id``]; :func:`pair_files` lists them
and :func:`load_pairs` loads a split's shards as one ``datasets.Dataset``), ``groups.parquet`` (one
row per group: ``group_id``, ``relevant`` text, ``members``, ``occurrences``, ``split``) and
``meta.json`` (counts, shards and the config). Same input, config and seed give byte-identical
files.

At scale (:func:`build_pairs`), memory is bounded by batches, not by the corpus: the relevant
subset of every tagset is computed over streamed record batches, DuckDB sorts the members by
relevant subset out of core (under a memory limit, spilling to disk), and the sampler reads the
groups back in that order, group by group, writing shards as it goes. The state a split's sampler
draws from (irrelevant-tag donors, relevant tags, values per key and, with ``pairs.swap_names``,
names) is capped by ``pairs.max_donors``, ``pairs.max_relevant_tags``, ``pairs.max_values_per_key``
and ``pairs.max_names``; below the caps it is exactly the whole split, so the rows equal those of
the in-memory algorithm (:func:`group_tagsets` + :class:`PairSampler`), which is what a corpus of
the bundled size gets.
"""
from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from ..config import PairsConfig
from ..errors import InputError
from ..files.atomic import atomic_path
from ..relevance import KeyMatcher
from ..runs import GROUPS_FILE, PAIRS_META, pair_files  # the pair-file layout lives in runs.py
from .bounded import Donors, Tags
from .group_members import Grouped, group_members, iter_split_groups, value_counts, write_members
from .grouping import SPLITS, OtherSplit
from .pair_sampling import PairSampler, SplitState
from .value_draws import WeightedChoice
from .parquet_writers import Shards


def _pairs_schema(cfg: PairsConfig):
    import pyarrow as pa

    schema = [("anchor", pa.string()), ("positive", pa.string())]
    if cfg.hard_negatives:
        schema.append(("negative", pa.string()))
    schema.append(("group_id", pa.int64()))
    if cfg.hard_negatives:
        schema.append(("negative_group_id", pa.int64()))
    return schema


def _release_arrow_memory() -> None:
    """Hand the memory Arrow's allocator keeps after a pass back to the system (on the 0.73 M
    corpus of eval/bench_scale.py the process's RSS fell by 80 MB after the first pass and by
    170 MB after the sort, measured together with a ``gc.collect``)."""
    import pyarrow as pa

    pa.default_memory_pool().release_unused()


def build_pairs(tagsets_path: str | Path, out_dir: str | Path, cfg: PairsConfig | None = None,
                matcher: KeyMatcher | None = None, *, generator=None, batch_rows: int = 1 << 15, memory_limit: str | None = None, threads: int | None = None,
                temp_directory: str | Path | None = None, overwrite: bool = False) -> dict:
    """Read an extract (or a corpus), group, sample pairs, split by group, write the pair dataset
    folder. ``generator`` (an :class:`~tagbert.synth.irrelevant.IrrelevantTagGenerator`) is used
    for ``generated_irrelevant`` / ``anchor_irrelevant``; the default generator uses every family.

    Streams in batches of ``batch_rows`` rows (the output does not depend on it); DuckDB runs
    under ``memory_limit`` (default 1GB) with ``threads`` and spills to ``temp_directory``
    (default: a temporary folder), where the intermediate files go too."""
    from . import extract_duckdb as ddb
    from .tagsets import open_tagsets

    cfg = cfg or PairsConfig()
    matcher = matcher or KeyMatcher.default()
    if generator is None and (cfg.generated_irrelevant or cfg.anchor_irrelevant):
        from ..synth.irrelevant import IrrelevantTagGenerator

        generator = IrrelevantTagGenerator(matcher)
    from ..files.atomic import scratch_dir
    from ..files.rules import check_replaceable

    open_tagsets(tagsets_path)  # a bad input, option or output fails here, before any work
    ddb.check_options(memory_limit=memory_limit, temp_directory=temp_directory)
    check_replaceable(out_dir, "pairs", overwrite=overwrite)
    with scratch_dir("tagbert-pairs", temp_directory) as work:
        with atomic_path(out_dir, is_dir=True, kind="pairs", overwrite=overwrite) as tmp:
            members = work / "members.parquet"
            n_tagsets, dropped = write_members(tagsets_path, matcher, members, batch_rows, names=bool(cfg.swap_names))
            _release_arrow_memory()
            with ddb.session(threads=threads, memory_limit=memory_limit or "1GB", temp_directory=work,
                             spatial=False, threads_option=False) as con:
                grouped = group_members(con, members, work, cfg, tmp / GROUPS_FILE, batch_rows, cfg.shard_rows)
                members.unlink()
                counts = grouped.counts
                if not counts["groups"]:
                    raise InputError(f"{tagsets_path}: no tagset has a relevant tag; nothing to pair")
                values = value_counts(con, work / "relevant_tags.parquet", cfg.max_values_per_key)
            _release_arrow_memory()  # what the batches of the sort left in Arrow's pool, before sampling
            report = {"tagsets": n_tagsets, "dropped_no_relevant_tags": dropped, "groups": counts["groups"],
                      "multi_member_groups": counts["multi_member_groups"]}
            shards, bounds = {}, {}
            for split in SPLITS:
                state, bounds[split] = _split_state(grouped, values[split], split, cfg)
                del values[split]
                out = _sample_split(tmp, work, split, state, grouped, matcher, cfg, generator, batch_rows)
                del state
                shards[split] = out.close()
                report[f"{split}_groups"] = counts[f"{split}_groups"]
                report[f"{split}_pairs"] = out.rows
            meta = {"source": str(tagsets_path), "config": asdict(cfg), "irrelevant_patterns": len(matcher),
                    "shards": shards, "kept_of_seen": bounds, **report}
            (tmp / PAIRS_META).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    report["output"] = str(out_dir)
    return report


def _split_state(grouped: Grouped, values: dict[str, dict[str, int]], split: str,
                 cfg: PairsConfig) -> tuple[SplitState, dict]:
    """What a split's sampler draws from (its capped donors, relevant tags, values per key and
    names), and how much of each was kept of how much was seen (``meta.json``'s ``kept_of_seen``)."""
    donors, tags, names = grouped.donors[split], grouped.tags[split], grouped.names[split]
    state = SplitState(Donors(donors.items()), {k: WeightedChoice(c) for k, c in values.items()},
                       Tags(tags.items()), names.items())
    bounds = {"donors": {"kept": len(state.donors), "seen": donors.seen},
              "relevant_tags": {"kept": len(state.relevant_tags), "seen": tags.seen},
              "values": {"kept": sum(len(c) for c in values.values())}}
    if cfg.swap_names:
        bounds["names"] = {"kept": len(state.names), "seen": names.seen}
    return state, bounds


def _sample_split(tmp: Path, work: Path, split: str, state: SplitState, grouped: Grouped, matcher: KeyMatcher,
                  cfg: PairsConfig, generator, batch_rows: int) -> Shards:
    """The pairs of a split's groups, read back group by group, in its shards (not yet closed)."""
    n_groups = grouped.counts[f"{split}_groups"]
    out = Shards(tmp, split, _pairs_schema(cfg), cfg.shard_rows, cfg.row_group_rows)
    if n_groups:
        sampler = PairSampler([], matcher, cfg, grouped.index, OtherSplit(grouped.index, split), generator,
                              split=split, state=state, n_groups=n_groups)
        cols = sampler.new_columns()
        for g in iter_split_groups(work / f"{split}.members.parquet", split, batch_rows):
            sampler.sample_group(g, cols)
            if len(cols["group_id"]) >= batch_rows:
                out.add(cols)
                cols = sampler.new_columns()
        out.add(cols)
    if split == "train" and out.rows == 0:
        raise InputError("no training pairs: every group fell in the validation split; lower val_fraction")
    return out


def read_pairs(pairs_dir: str | Path, split: str = "train", columns: list[str] | None = None):
    """A split's shards as one ``pyarrow.Table`` (in shard order)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pa.concat_tables([pq.read_table(f, columns=columns) for f in pair_files(pairs_dir, split)])


def load_pairs(pairs_dir: str | Path, split: str = "train"):
    """The pair dataset split (all its shards, in order) as one Hugging Face ``datasets.Dataset``."""
    from datasets import Dataset

    files = pair_files(pairs_dir, split)
    return Dataset.from_parquet([str(f) for f in files] if len(files) > 1 else str(files[0]))
