"""Passes 1 and 2 of :func:`~tagbert.data.pairs.build_pairs`, out of core: every tagset with a
relevant tag becomes a member row (:func:`write_members`); DuckDB sorts the members by relevant
subset and the sorted stream is cut into groups (:func:`group_members`), written to
``groups.parquet`` and to one members file per split, while the capped state each split's sampler
draws from is collected. The sampler reads a split's groups back with :func:`iter_split_groups`."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..config import PairsConfig
from ..relevance import KeyMatcher
from ..tags import Tagset, serialize
from .bounded import BottomK, Donors, Members, mix64
from .grouping import SPLITS, Group, GroupIndex, canonical_hash, split_of
from .parquet_writers import TableWriter


def write_members(tagsets_path, matcher: KeyMatcher, path: Path, batch_rows: int,
                  names: bool = False) -> tuple[int, int]:
    """Pass 1 of :func:`~tagbert.data.pairs.build_pairs` over the corpus, in batches: every tagset with a relevant tag as one row of ``path``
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


@dataclass
class OpenGroup:
    """The group the sorted member stream is in: its relevant subset (canonical order), id, split,
    and its members and their occurrences so far."""
    rel_keys: list[str]
    rel_values: list[str]
    group_id: int
    split: str
    members: int = 0
    occurrences: int = 0

    def holds(self, rel_keys: list[str], rel_values: list[str]) -> bool:
        return rel_keys == self.rel_keys and rel_values == self.rel_values


@dataclass
class Grouped:
    """What pass 2 hands the sampler: the counts (``groups``, ``multi_member_groups``,
    ``{split}_groups``), the group index, and per split the capped samples of irrelevant-tag
    donors, relevant tags and names."""
    counts: dict[str, int]
    index: GroupIndex
    donors: dict[str, BottomK]
    tags: dict[str, BottomK]
    names: dict[str, BottomK]


def _strings():
    import pyarrow as pa

    return pa.list_(pa.string())


@dataclass
class _GroupCutter:
    """Cuts the member stream, sorted by relevant subset, into groups (ids in that order)."""
    cfg: PairsConfig
    work: Path
    groups_path: Path
    batch_rows: int
    shard_rows: int
    counts: dict = field(default_factory=lambda: {"groups": 0, "multi_member_groups": 0,
                                                  **{f"{s}_groups": 0 for s in SPLITS}})
    group_cols: dict = field(default_factory=lambda: {c: [] for c in ("group_id", "relevant", "members",
                                                                      "occurrences", "split")})
    current: OpenGroup | None = None

    def __post_init__(self):
        from array import array

        import pyarrow as pa

        member_schema = [("group_id", pa.int64()), ("keys", _strings()), ("values", _strings())]
        self.split_files = {s: TableWriter(self.work / f"{s}.members.parquet", member_schema,
                                           rows_per_group=self.batch_rows) for s in SPLITS}
        self.rel_tags = TableWriter(self.work / "relevant_tags.parquet",
                                    [("split", pa.string()), ("k", pa.string()), ("v", pa.string())],
                                    rows_per_group=self.batch_rows)
        self.groups_out = TableWriter(self.groups_path, [("group_id", pa.int64()), ("relevant", pa.string()),
                                                         ("members", pa.int64()), ("occurrences", pa.int64()),
                                                         ("split", pa.string())], rows_per_group=self.shard_rows)
        salt = mix64(self.cfg.seed)
        self.donors = {s: BottomK(self.cfg.max_donors, salt ^ 1 ^ (i << 8)) for i, s in enumerate(SPLITS)}
        self.tags = {s: BottomK(self.cfg.max_relevant_tags, salt ^ 2 ^ (i << 8)) for i, s in enumerate(SPLITS)}
        self.names = {s: BottomK(self.cfg.max_names, salt ^ 3 ^ (i << 8)) for i, s in enumerate(SPLITS)}
        self.hashes, self.split_codes = array("Q"), bytearray()

    def open_group(self, rel_keys: list[str], rel_values: list[str], tag_cols: dict) -> OpenGroup:
        """The next group: its id, text and split recorded, its relevant tags sampled and listed."""
        gid = self.counts["groups"]
        self.counts["groups"] += 1
        canonical = tuple(zip(rel_keys, rel_values))  # rel_keys, rel_values are in canonical order
        text = serialize(Tagset(canonical), sort=True)
        split = split_of(text, self.cfg.val_fraction, self.cfg.seed)
        self.counts[f"{split}_groups"] += 1
        self.hashes.append(canonical_hash(canonical))
        self.split_codes.append(SPLITS.index(split))
        for col, val in zip(("group_id", "relevant", "split"), (gid, text, split)):
            self.group_cols[col].append(val)
        for kk, vv in zip(rel_keys, rel_values):
            self.tags[split].add(Donors.encode(((kk, vv),)))
            tag_cols["split"].append(split)
            tag_cols["k"].append(kk)
            tag_cols["v"].append(vv)
        return OpenGroup(rel_keys, rel_values, gid, split)

    def close_group(self, g: OpenGroup) -> None:
        self.group_cols["members"].append(g.members)
        self.group_cols["occurrences"].append(g.occurrences)
        self.counts["multi_member_groups"] += g.members >= 2

    def add_batch(self, batch) -> None:
        """One batch of the sorted stream: each row joins the open group or opens the next one."""
        member_cols = {s: {"group_id": [], "keys": [], "values": []} for s in SPLITS}
        tag_cols = {"split": [], "k": [], "v": []}
        for rkeys, rvals, k, v, donor, name, c in zip(*(batch.column(i).to_pylist() for i in range(7))):
            if self.current is None or not self.current.holds(rkeys, rvals):
                if self.current is not None:
                    self.close_group(self.current)
                self.current = self.open_group(rkeys, rvals, tag_cols)
            g = self.current
            g.members += 1
            g.occurrences += c
            if donor is not None:
                self.donors[g.split].add(donor)
            if name is not None:
                self.names[g.split].add(name)
            mc = member_cols[g.split]
            mc["group_id"].append(g.group_id)
            mc["keys"].append(k)
            mc["values"].append(v)
        for s in SPLITS:
            if member_cols[s]["group_id"]:
                self.split_files[s].add(member_cols[s])
        self.rel_tags.add(tag_cols)
        done = len(self.group_cols["members"])  # the open group's counts are not final yet
        if done >= self.batch_rows:
            self.groups_out.add({c: vals[:done] for c, vals in self.group_cols.items()})
            self.group_cols = {c: vals[done:] for c, vals in self.group_cols.items()}

    def finish(self) -> Grouped:
        if self.current is not None:
            self.close_group(self.current)
        self.groups_out.add(self.group_cols)
        for w in (*self.split_files.values(), self.rel_tags, self.groups_out):
            w.close()
        return Grouped(self.counts, GroupIndex(self.hashes, self.split_codes), self.donors, self.tags, self.names)


def group_members(con, members: Path, work: Path, cfg: PairsConfig, groups_path: Path,
                  batch_rows: int, shard_rows: int) -> Grouped:
    """Pass 2: DuckDB sorts the members by (relevant subset, tagset, row) out of core; the sorted
    stream is cut into groups (ids in that order), which are written to ``groups_path``, their
    members to one file per split, and the split state is collected (capped)."""
    from .extract_duckdb import sql_string

    query = f"""SELECT rel_keys, rel_values, keys, "values", donor, name, count FROM read_parquet({sql_string(members)})
                ORDER BY list_zip(rel_keys, rel_values), list_sort(list_zip(keys, "values")), row"""
    cutter = _GroupCutter(cfg, work, groups_path, batch_rows, shard_rows)
    for batch in con.execute(query).to_arrow_reader(batch_rows):
        cutter.add_batch(batch)
    return cutter.finish()


def value_counts(con, path: Path, cap: int) -> dict[str, dict[str, dict[str, int]]]:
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


def iter_split_groups(path: Path, split: str, batch_rows: int):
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
