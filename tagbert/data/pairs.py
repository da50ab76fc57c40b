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
from ..runs import pair_files  # the pair-file layout lives in runs.py
from ..tags import Tagset, serialize
from .bounded import BottomK, Donors, Members, Tags, mix64
from .grouping import SPLITS, Group, GroupIndex, OtherSplit, canonical_hash, split_of
from .pair_sampling import PairSampler, SplitState, WeightedChoice
from .parquet_writers import Shards, TableWriter


def _pairs_schema(cfg: PairsConfig):
    import pyarrow as pa

    schema = [("anchor", pa.string()), ("positive", pa.string())]
    if cfg.hard_negatives:
        schema.append(("negative", pa.string()))
    schema.append(("group_id", pa.int64()))
    if cfg.hard_negatives:
        schema.append(("negative_group_id", pa.int64()))
    return schema


def _members_file(tagsets_path, matcher: KeyMatcher, path: Path, batch_rows: int,
                  names: bool = False) -> tuple[int, int]:
    """Pass 1 over the corpus, in batches: every tagset with a relevant tag as one row of ``path``
    (its relevant subset in canonical order, its tags in their own order, its irrelevant subset as
    a tag string, its irrelevant ``name`` if ``names``, count, row number). Returns (tagsets read,
    tagsets without relevant tags)."""
    import pyarrow as pa

    from .tagsets import iter_tagset_batches

    strings = pa.list_(pa.string())
    writer = TableWriter(path, [("rel_keys", strings), ("rel_values", strings), ("keys", strings),
                                 ("values", strings), ("donor", pa.string()), ("name", pa.string()),
                                 ("count", pa.int64()), ("row", pa.int64())], rows_per_group=batch_rows)
    rows = dropped = 0
    for table in iter_tagset_batches(tagsets_path, batch_rows=batch_rows):
        cols: dict[str, list] = {n: [] for n in ("rel_keys", "rel_values", "keys", "values", "donor", "name",
                                                 "count", "row")}
        keys, values, counts = (table.column(n).to_pylist() for n in ("keys", "values", "count"))
        for k, v, c in zip(keys, values, counts):
            ts = Tagset.from_osm(k, v)
            rel = matcher.relevant_subset(ts)
            rows += 1
            if not len(rel):
                dropped += 1
                continue
            irr = matcher.irrelevant_subset(ts)
            canon = rel.canonical
            cols["rel_keys"].append([kk for kk, _ in canon])
            cols["rel_values"].append([vv for _, vv in canon])
            cols["keys"].append([kk for kk, _ in ts.pairs])
            cols["values"].append([vv for _, vv in ts.pairs])
            cols["donor"].append(Donors.encode(irr.pairs) if len(irr) else None)
            cols["name"].append(irr["name"] if names and "name" in irr else None)
            cols["count"].append(c)
            cols["row"].append(rows - 1)
        writer.add(cols)
    writer.close()
    return rows, dropped


def _group_members(con, members: Path, work: Path, cfg: PairsConfig, groups_path: Path,
                   batch_rows: int, shard_rows: int) -> dict:
    """Pass 2: DuckDB sorts the members by (relevant subset, tagset, row) out of core; the sorted
    stream is cut into groups (ids in that order), which are written to ``groups_path``, their
    members to one file per split, and the split state is collected (capped)."""
    from array import array

    import pyarrow as pa

    from .extract_duckdb import sql_string

    strings = pa.list_(pa.string())
    member_schema = [("group_id", pa.int64()), ("keys", strings), ("values", strings)]
    split_files = {s: TableWriter(work / f"{s}.members.parquet", member_schema, rows_per_group=batch_rows)
                   for s in SPLITS}
    rel_tags = TableWriter(work / "relevant_tags.parquet",
                            [("split", pa.string()), ("k", pa.string()), ("v", pa.string())], rows_per_group=batch_rows)
    groups_out = TableWriter(groups_path, [("group_id", pa.int64()), ("relevant", pa.string()),
                                            ("members", pa.int64()), ("occurrences", pa.int64()),
                                            ("split", pa.string())], rows_per_group=shard_rows)
    salt = mix64(cfg.seed)
    donors = {s: BottomK(cfg.max_donors, salt ^ 1 ^ (i << 8)) for i, s in enumerate(SPLITS)}
    tags = {s: BottomK(cfg.max_relevant_tags, salt ^ 2 ^ (i << 8)) for i, s in enumerate(SPLITS)}
    names = {s: BottomK(cfg.max_names, salt ^ 3 ^ (i << 8)) for i, s in enumerate(SPLITS)}
    hashes, split_codes = array("Q"), bytearray()
    counts = {"groups": 0, "multi_member_groups": 0, **{f"{s}_groups": 0 for s in SPLITS}}

    query = f"""SELECT rel_keys, rel_values, keys, "values", donor, name, count FROM read_parquet({sql_string(members)})
                ORDER BY list_zip(rel_keys, rel_values), list_sort(list_zip(keys, "values")), row"""
    reader = con.execute(query).to_arrow_reader(batch_rows)
    group_cols = {"group_id": [], "relevant": [], "members": [], "occurrences": [], "split": []}
    current = None  # [rel_keys, rel_values, split, members, occurrences]

    def finish(g) -> None:
        group_cols["members"].append(g[3])
        group_cols["occurrences"].append(g[4])
        counts["multi_member_groups"] += g[3] >= 2

    for batch in reader:
        rk, rv, ks, vs, ds, ns, cs = (batch.column(i).to_pylist() for i in range(7))
        member_cols = {s: {"group_id": [], "keys": [], "values": []} for s in SPLITS}
        tag_cols = {"split": [], "k": [], "v": []}
        for rkeys, rvals, k, v, donor, name, c in zip(rk, rv, ks, vs, ds, ns, cs):
            if current is None or rkeys != current[0] or rvals != current[1]:
                if current is not None:
                    finish(current)
                gid = counts["groups"]
                counts["groups"] += 1
                canonical = tuple(zip(rkeys, rvals))  # rel_keys, rel_values are in canonical order
                text = serialize(Tagset(canonical), sort=True)
                split = split_of(text, cfg.val_fraction, cfg.seed)
                counts[f"{split}_groups"] += 1
                hashes.append(canonical_hash(canonical))
                split_codes.append(SPLITS.index(split))
                for col, val in zip(("group_id", "relevant", "split"), (gid, text, split)):
                    group_cols[col].append(val)
                for kk, vv in zip(rkeys, rvals):
                    tags[split].add(Donors.encode(((kk, vv),)))
                    tag_cols["split"].append(split)
                    tag_cols["k"].append(kk)
                    tag_cols["v"].append(vv)
                current = [rkeys, rvals, split, 0, 0]
            split, gid = current[2], counts["groups"] - 1
            current[3] += 1
            current[4] += c
            if donor is not None:
                donors[split].add(donor)
            if name is not None:
                names[split].add(name)
            mc = member_cols[split]
            mc["group_id"].append(gid)
            mc["keys"].append(k)
            mc["values"].append(v)
        for s in SPLITS:
            if member_cols[s]["group_id"]:
                split_files[s].add(member_cols[s])
        rel_tags.add(tag_cols)
        done = len(group_cols["members"])  # the open group's counts are not final yet
        if done >= batch_rows:
            groups_out.add({c: vals[:done] for c, vals in group_cols.items()})
            group_cols = {c: vals[done:] for c, vals in group_cols.items()}
    if current is not None:
        finish(current)
    groups_out.add(group_cols)
    for w in (*split_files.values(), rel_tags, groups_out):
        w.close()
    return {"counts": counts, "index": GroupIndex(hashes, split_codes),
            "donors": donors, "tags": tags, "names": names}


def _value_counts(con, path: Path, cap: int) -> dict[str, dict[str, dict[str, int]]]:
    """Per split and meaningful key, how many groups have each value (DuckDB ``GROUP BY``); at
    most ``cap`` values per key, the most frequent (ties: the smaller value)."""
    from .extract_duckdb import sql_string

    out: dict[str, dict[str, dict[str, int]]] = {s: {} for s in SPLITS}
    reader = con.execute(f"""
        SELECT split, k, v, n FROM (
            SELECT split, k, v, count(*) AS n FROM read_parquet({sql_string(path)}) GROUP BY split, k, v)
        QUALIFY row_number() OVER (PARTITION BY split, k ORDER BY n DESC, v) <= {int(cap)}""").to_arrow_reader(1 << 16)
    for batch in reader:
        for split, k, v, n in zip(*(batch.column(i).to_pylist() for i in range(4))):
            out[split].setdefault(k, {})[v] = n
    return out


def _iter_groups(path: Path, split: str, batch_rows: int):
    """The groups of a split's members file (rows sorted by group), one :class:`Group` at a time."""
    import pyarrow.parquet as pq

    gid, keys, values = None, [], []
    for batch in pq.ParquetFile(path).iter_batches(batch_size=batch_rows):
        gids, ks, vs = (batch.column(i).to_pylist() for i in range(3))
        for g, k, v in zip(gids, ks, vs):
            if g != gid:
                if gid is not None:
                    yield Group(gid, Tagset(), Members(keys, values), split=split)
                gid, keys, values = g, [], []
            keys.append(k)
            values.append(v)
    if gid is not None:
        yield Group(gid, Tagset(), Members(keys, values), split=split)


def _release_arrow_memory() -> None:
    """Hand the memory Arrow's allocator keeps after a pass back to the system (on the 0.73 M
    corpus of benchmarks/bench_scale.py the process's RSS fell by 80 MB after the first pass and by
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
            n_tagsets, dropped = _members_file(tagsets_path, matcher, members, batch_rows, names=bool(cfg.swap_names))
            _release_arrow_memory()
            with ddb.session(threads=threads, memory_limit=memory_limit or "1GB", temp_directory=work,
                             spatial=False, threads_option=False) as con:
                grouped = _group_members(con, members, work, cfg, tmp / "groups.parquet", batch_rows, cfg.shard_rows)
                members.unlink()
                counts = grouped["counts"]
                if not counts["groups"]:
                    raise InputError(f"{tagsets_path}: no tagset has a relevant tag; nothing to pair")
                values = _value_counts(con, work / "relevant_tags.parquet", cfg.max_values_per_key)
            _release_arrow_memory()  # what the batches of the sort left in Arrow's pool, before sampling
            index = grouped["index"]
            report = {"tagsets": n_tagsets, "dropped_no_relevant_tags": dropped, "groups": counts["groups"],
                      "multi_member_groups": counts["multi_member_groups"]}
            shards, bounds = {}, {}
            schema = _pairs_schema(cfg)
            for split in SPLITS:
                donors, tags, names = (grouped[part][split] for part in ("donors", "tags", "names"))
                state = SplitState(Donors(donors.items()),
                                   {k: WeightedChoice(c) for k, c in values[split].items()}, Tags(tags.items()),
                                   names.items())
                bounds[split] = {"donors": {"kept": len(state.donors), "seen": donors.seen},
                                 "relevant_tags": {"kept": len(state.relevant_tags), "seen": tags.seen},
                                 "values": {"kept": sum(len(c) for c in values[split].values())}}
                if cfg.swap_names:
                    bounds[split]["names"] = {"kept": len(state.names), "seen": names.seen}
                del values[split]
                out = Shards(tmp, split, schema, cfg.shard_rows, cfg.row_group_rows)
                if counts[f"{split}_groups"]:
                    sampler = PairSampler([], matcher, cfg, index, OtherSplit(index, split), generator,
                                          split=split, state=state, n_groups=counts[f"{split}_groups"])
                    cols = sampler.new_columns()
                    for g in _iter_groups(work / f"{split}.members.parquet", split, batch_rows):
                        sampler.sample_group(g, cols)
                        if len(cols["group_id"]) >= batch_rows:
                            out.add(cols)
                            cols = sampler.new_columns()
                    out.add(cols)
                    del sampler, state
                if split == "train" and out.rows == 0:
                    raise InputError("no training pairs: every group fell in the validation split; lower val_fraction")
                shards[split] = out.close()
                report[f"{split}_groups"] = counts[f"{split}_groups"]
                report[f"{split}_pairs"] = out.rows
            meta = {"source": str(tagsets_path), "config": asdict(cfg), "irrelevant_patterns": len(matcher),
                    "shards": shards, "kept_of_seen": bounds, **report}
            (tmp / "meta.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    report["output"] = str(out_dir)
    return report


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
