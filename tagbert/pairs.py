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

import hashlib
import json
import random
import re
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .config import PairsConfig
from .errors import InputError
from .io import atomic_path
from .relevance import KeyMatcher
from .runs import pair_files, shard_name  # the shard layout lives in runs.py; pair_files is re-exported
from .splits import in_share
from .tags import Tagset, parse, serialize

SPLITS = ("train", "validation")
NO_GROUP = -1
"""Group id of a hard negative whose edited tagset is no real group (it never equals a group id);
``tagbert.loss`` masks by it."""

# Keys an HD map reads most (road class, lanes and their directions, speed, turn lanes, surface,
# junctions, access, structures, cycle and foot infrastructure, width) and the keys that say what a
# point of interest is: the one-edit hard negatives edit these ``focus_keys_weight`` times as often.
FOCUS_KEYS = frozenset({
    "highway", "lanes", "lanes:forward", "lanes:backward", "lanes:both_ways", "oneway", "maxspeed",
    "maxspeed:forward", "maxspeed:backward", "turn:lanes", "turn:lanes:forward", "turn:lanes:backward",
    "surface", "junction", "access", "motor_vehicle", "bicycle", "foot", "bridge", "tunnel", "layer",
    "cycleway", "cycleway:left", "cycleway:right", "cycleway:both", "sidewalk", "sidewalk:left",
    "sidewalk:right", "sidewalk:both", "width", "lit", "smoothness", "crossing", "railway", "service",
    "amenity", "shop", "cuisine", "vending", "tourism", "leisure", "building", "landuse", "natural",
    "office", "craft", "healthcare", "sport", "barrier", "power", "man_made", "public_transport",
})
_NUMBER = re.compile(r"^(-?\d+(?:\.\d+)?)(\s*(?:mph|km/h|knots|m|ft|t|%))?$")


def _split_of(canonical_text: str, val_fraction: float, seed: int) -> str:
    """Stable split by a hash of the group's relevant tags: adding data never moves a group."""
    return "validation" if in_share(canonical_text, val_fraction, seed) else "train"


@dataclass
class Group:
    group_id: int
    relevant: Tagset
    members: list[Tagset] = field(default_factory=list)
    occurrences: int = 0
    split: str = "train"


def group_tagsets(tagsets: list[tuple[Tagset, int]], matcher: KeyMatcher, *,
                  val_fraction: float = 0.1, seed: int = 0) -> tuple[list[Group], int]:
    """Group unique tagsets by relevant subset. Returns (groups sorted by relevant text with
    ids 0..n-1, number of tagsets dropped because their relevant subset is empty)."""
    by_relevant: dict[tuple, list] = defaultdict(lambda: [[], 0])
    dropped = 0
    for ts, count in tagsets:
        rel = matcher.relevant_subset(ts)
        if not len(rel):
            dropped += 1
            continue
        entry = by_relevant[rel.canonical]
        entry[0].append(ts)
        entry[1] += count
    groups = []
    for gid, canon in enumerate(sorted(by_relevant)):
        members, occ = by_relevant[canon]
        rel = Tagset(canon)
        text = serialize(rel, sort=True)
        members = sorted(members, key=lambda t: t.canonical)
        groups.append(Group(gid, rel, members, occ, _split_of(text, val_fraction, seed)))
    return groups, dropped


class _WeightedChoice:
    """Frequency-weighted choice among values (``random.choices`` on cumulative weights, built
    once), avoiding one value."""

    def __init__(self, counts: dict[str, int]):
        self.values = sorted(counts)
        self.cum, total = [], 0
        for v in self.values:
            total += counts[v]
            self.cum.append(total)

    def draw(self, rng: random.Random, exclude: str | None = None, tries: int = 8) -> str | None:
        if not self.values or (len(self.values) == 1 and self.values[0] == exclude):
            return None
        for _ in range(tries):
            [v] = rng.choices(self.values, cum_weights=self.cum)
            if v != exclude:
                return v
        others = [v for v in self.values if v != exclude]
        return rng.choice(others) if others else None


@dataclass
class SplitState:
    """What a split's sampler draws from besides its groups: ``donors`` (the irrelevant subsets
    of the split's members, as tag pairs), ``values`` (per meaningful key, the values seen with it),
    ``relevant_tags`` (every relevant tag of every group, repeats included) and, for
    ``swap_names``, ``names`` (the ``name`` of every member that has one, repeats included)."""

    donors: Sequence
    values: dict
    relevant_tags: Sequence
    names: Sequence = ()

    @classmethod
    def of_groups(cls, groups: Iterable[Group], matcher: KeyMatcher, *, names: bool = False) -> "SplitState":
        """The state of a list of groups in memory, uncapped (``names`` only when asked for)."""
        donors: list[tuple[tuple[str, str], ...]] = []
        values: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        relevant_tags: list[tuple[str, str]] = []
        name_list: list[str] = []
        for g in groups:
            for m in g.members:
                irr = matcher.irrelevant_subset(m)
                if len(irr):
                    donors.append(irr.pairs)
                if names and "name" in irr:
                    name_list.append(irr["name"])
            for k, v in g.relevant.pairs:
                values[k][v] += 1
                relevant_tags.append((k, v))
        return cls(donors, {k: _WeightedChoice(c) for k, c in values.items()}, relevant_tags, name_list)


class PairSampler:
    """Draws pairs (and one-edit hard negatives) for the groups of one split.

    ``known_groups`` maps a relevant subset's canonical form to its group id (``.get``) and
    ``forbidden_groups`` holds the other split's group ids (``in``). ``state`` (a
    :class:`SplitState`) defaults to the state of ``groups``; the streaming :func:`build_pairs`
    passes its own, with ``groups`` empty and the groups given to :meth:`sample_group` one by one.
    """

    def __init__(self, groups: list[Group], matcher: KeyMatcher, cfg: PairsConfig,
                 known_groups, forbidden_groups, generator=None, *, split: str | None = None,
                 state: SplitState | None = None):
        self.groups, self.matcher, self.cfg, self.generator = groups, matcher, cfg, generator
        self.known_groups, self.forbidden = known_groups, forbidden_groups
        if split is None:
            split = groups[0].split if groups else ""
        self.rng = random.Random(f"{cfg.seed}:{split}")
        # donors of irrelevant tags, and the values seen with every meaningful key, in this split
        state = state or SplitState.of_groups(groups, matcher, names=bool(cfg.swap_names))
        self.donors, self.values, self.relevant_tags = state.donors, state.values, state.relevant_tags
        self.names = state.names

    # -- positives -----------------------------------------------------------------------------
    def vary_irrelevant(self, ts: Tagset) -> Tagset:
        """The same tagset with only irrelevant tags changed: each dropped with probability
        ``drop_irrelevant``, then new ones added (replacing the value where the key exists):
        with probability ``generated_irrelevant`` a bundle from the irrelevant-tag generator,
        otherwise 1..``transplant_max`` tags of another real tagset's irrelevant tags; then with
        probability ``swap_names`` the name of another tagset of the split."""
        rng, cfg = self.rng, self.cfg
        tags = {k: v for k, v in ts.pairs if not (self.matcher.is_irrelevant(k) and rng.random() < cfg.drop_irrelevant)}
        if self.generator is not None and rng.random() < cfg.generated_irrelevant:
            tags.update(self.generator.sample(rng, ts, max_tags=cfg.generated_max_tags))
        elif self.donors and cfg.transplant_max > 0:
            donor = self.donors[rng.randrange(len(self.donors))]
            for k, v in rng.sample(donor, min(len(donor), rng.randint(1, cfg.transplant_max))):
                tags[k] = v
        if cfg.swap_names and self.names and rng.random() < cfg.swap_names:  # no draw when off: same bytes
            tags["name"] = self.names[rng.randrange(len(self.names))]
        return Tagset(list(tags.items()))

    def dress_anchor(self, ts: Tagset) -> Tagset:
        """With probability ``anchor_irrelevant``, the anchor with generated irrelevant tags added
        (existing ones kept), so that both sides of a pair carry irrelevant tags."""
        if self.generator is None or self.rng.random() >= self.cfg.anchor_irrelevant:
            return ts
        tags = dict(ts.pairs)
        for k, v in self.generator.sample(self.rng, ts, max_tags=self.cfg.generated_max_tags):
            tags.setdefault(k, v)
        return Tagset(list(tags.items()))

    def positive_pair(self, g: Group) -> tuple[Tagset, Tagset]:
        rng = self.rng
        if len(g.members) >= 2:
            a, p = rng.sample(g.members, 2)
            if rng.random() < self.cfg.augment_multi_member:
                p = self.vary_irrelevant(p)
            return self.dress_anchor(a), p
        a = self.dress_anchor(g.members[0])
        for _ in range(4):  # a variant identical to the anchor teaches nothing
            p = self.vary_irrelevant(a)
            if p != a:
                break
        return a, p

    # -- hard negatives ------------------------------------------------------------------------
    def one_edit(self, anchor: Tagset) -> Tagset | None:
        """The anchor with one meaningful tag edited: its value changed (most often; a number to a
        neighbouring number with probability ``numeric_neighbours``, else to another value seen
        with that key), or the tag removed, or a meaningful tag of another tagset added. Keys in
        :data:`FOCUS_KEYS` are picked ``focus_keys_weight`` times as often as other keys."""
        rng = self.rng
        relevant = [k for k, _ in anchor.pairs if self.matcher.is_relevant(k)]
        weights = [self.cfg.focus_keys_weight if k in FOCUS_KEYS else 1.0 for k in relevant]
        r = rng.random()
        if r < 0.6:
            for _ in range(4):
                [k] = rng.choices(relevant, weights)
                v = None
                if rng.random() < self.cfg.numeric_neighbours:
                    v = neighbour_number(anchor[k], rng)
                if v is None and k in self.values:
                    v = self.values[k].draw(rng, exclude=anchor[k])
                if v is not None:
                    return Tagset.from_valid_pairs([(kk, v if kk == k else vv) for kk, vv in anchor.pairs])
        if r < 0.8 and len(relevant) >= 2:
            [k] = rng.choices(relevant, weights)
            return Tagset.from_valid_pairs([(kk, vv) for kk, vv in anchor.pairs if kk != k])
        for _ in range(8):
            k, v = self.relevant_tags[rng.randrange(len(self.relevant_tags))]
            if k not in anchor:
                return Tagset.from_valid_pairs(list(anchor.pairs) + [(k, v)])
        return None

    def hard_negative(self, anchor: Tagset) -> tuple[Tagset, int] | None:
        for _ in range(4):
            neg = self.one_edit(anchor)
            if neg is None:
                return None
            gid = self.known_groups.get(self.matcher.relevant_subset(neg).canonical, NO_GROUP)
            if gid not in self.forbidden:  # never leak the other split's groups into this one
                return neg, gid
        return None

    def new_columns(self) -> dict[str, list]:
        cols: dict[str, list] = {"anchor": [], "positive": [], "group_id": []}
        if self.cfg.hard_negatives:
            cols["negative"], cols["negative_group_id"] = [], []
        return cols

    def sample_group(self, g: Group, cols: dict[str, list]) -> None:
        """Append ``pairs_per_group`` rows of group ``g`` to ``cols`` (fewer when no hard negative
        can be made); the RNG stream goes on from the previous group."""
        cfg, rng = self.cfg, self.rng
        for _ in range(cfg.pairs_per_group):
            a, p = self.positive_pair(g)
            if cfg.hard_negatives:
                hn = self.hard_negative(a)
                if hn is None:
                    continue  # no edit possible (a single tag with a single value seen)
                cols["negative"].append(serialize(hn[0], rng=rng))
                cols["negative_group_id"].append(hn[1])
            cols["anchor"].append(serialize(a, rng=rng))
            cols["positive"].append(serialize(p, rng=rng))
            cols["group_id"].append(g.group_id)

    def rows(self) -> dict[str, list]:
        cols = self.new_columns()
        for g in self.groups:
            self.sample_group(g, cols)
        return cols


def neighbour_number(value: str, rng: random.Random) -> str | None:
    """A neighbouring number in the same format and unit: ``2`` -> ``1``/``3``, ``50`` -> ``40``/
    ``60`` (speeds move by 10, or 5 in mph), ``3.5`` -> ``3.0``/``4.0``, ``30 mph`` -> ``25 mph``/
    ``35 mph``; None for a value that is not a number (``yes``, ``2;3``)."""
    m = _NUMBER.match(value)
    if m is None:
        return None
    number, unit = m.group(1), m.group(2) or ""
    if "." in number:
        x = float(number)
        step = 0.5 if abs(x) < 10 else 1.0
        out = x + rng.choice((-step, step))
        if out <= 0 < x:
            out = x + step
        return f"{out:.{len(number.split('.')[1])}f}{unit}"
    n = int(number)
    step = 5 if "mph" in unit else (10 if n >= 20 and n % 10 == 0 else 1)
    out = n + rng.choice((-step, step))
    if out <= 0 < n:   # 1 lane has one neighbour; never 0 or below for a positive quantity
        out = n + step
    return f"{out}{unit}"


# -- bounded state ----------------------------------------------------------------------------------
_MASK64 = (1 << 64) - 1


def _mix64(x: int) -> int:
    """splitmix64's finaliser: a fixed pseudo-random 64-bit number for each integer."""
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


class _BottomK:
    """At most ``cap`` items of a stream: every item, in stream order, while the stream has at
    most ``cap``; beyond that the ``cap`` items whose position has the smallest hash (fixed by
    ``salt``), still in stream order. The stream order here is the sorted order of the groups, so
    the choice depends on the data and the seed only, never on the input's row order. Items are
    kept in a list beside an array of their hashes; past 1.25 ``cap`` items the list is cut back
    to the ``cap`` smallest hashes and later items above that bound are not kept."""

    def __init__(self, cap: int, salt: int):
        from array import array

        self.cap, self.salt, self.seen = cap, salt & _MASK64, 0
        self.items_, self.hashes, self.bound = [], array("Q"), _MASK64

    def add(self, item) -> None:
        h = _mix64(self.seen ^ self.salt)
        self.seen += 1
        if h > self.bound:
            return
        self.items_.append(item)
        self.hashes.append(h)
        if len(self.items_) > self.cap + self.cap // 4:
            self._cut()

    def _cut(self) -> None:
        from array import array

        import numpy as np

        h = np.frombuffer(self.hashes, dtype=np.uint64)
        if len(h) <= self.cap:
            return
        self.bound = int(np.partition(h, self.cap - 1)[self.cap - 1])  # positions' hashes are distinct
        keep = (h <= self.bound).tolist()
        self.items_ = [it for it, k in zip(self.items_, keep) if k]
        self.hashes = array("Q", h[h <= self.bound].tolist())

    def items(self) -> list:
        self._cut()
        return self.items_


class _Donors(Sequence):
    """Irrelevant subsets kept as one string each (compact), read back as tag pairs: the keys and
    values joined by NUL, or, for the rare tagset with a NUL in a tag, NUL + its tag string."""

    def __init__(self, texts: list[str]):
        self.texts = texts

    @staticmethod
    def encode(pairs: tuple[tuple[str, str], ...]) -> str:
        flat = [x for pair in pairs for x in pair]
        if any("\0" in x for x in flat):
            return "\0" + serialize(Tagset(pairs))
        return "\0".join(flat)

    def __len__(self) -> int:
        return len(self.texts)

    def __getitem__(self, i):
        text = self.texts[i]
        if text.startswith("\0"):  # a key is never empty, so a plain join never starts with NUL
            return parse(text[1:]).pairs
        flat = text.split("\0")
        return tuple(zip(flat[::2], flat[1::2]))


class _Tags(_Donors):
    """Single tags kept as strings (see :class:`_Donors`), read back as (key, value)."""

    def __getitem__(self, i):
        return super().__getitem__(i)[0]


class _Members(Sequence):
    """A group's members kept as key and value lists; a Tagset is built when a member is drawn."""

    def __init__(self, keys: list, values: list):
        self.keys, self.values, self._cache = keys, values, {}

    def __len__(self) -> int:
        return len(self.keys)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        ts = self._cache.get(i)
        if ts is None:
            if len(self._cache) > 64:
                self._cache.clear()
            ts = self._cache[i] = Tagset.from_valid_pairs(zip(self.keys[i], self.values[i]))  # an extract's tagset
        return ts


def _canonical_hash(canonical: tuple) -> int:
    """64 bits of blake2b of the canonical form's ``repr`` (which no two tagsets share)."""
    return int.from_bytes(hashlib.blake2b(repr(canonical).encode(), digest_size=8).digest(), "big")


class GroupIndex:
    """Relevant subset (canonical form) -> group id, in 16 bytes per group: a sorted array of
    64-bit hashes of the groups' canonical forms and the group id of each. ``get`` takes a hash
    match for the group (a tagset that is no group matches one with probability about
    groups / 2**64 per lookup; two groups that share a hash are refused when the index is built)."""

    def __init__(self, hashes, splits):
        import numpy as np

        h = np.frombuffer(hashes, dtype=np.uint64) if isinstance(hashes, (bytes, memoryview)) or hasattr(hashes, "typecode") \
            else np.asarray(hashes, dtype=np.uint64)
        self.order = np.argsort(h, kind="stable")
        self.sorted = h[self.order]
        if len(h) > 1 and bool((self.sorted[1:] == self.sorted[:-1]).any()):
            raise RuntimeError("two relevant groups share a 64-bit hash; please report this input")
        self.splits = np.asarray(splits, dtype=np.uint8)

    def get(self, canonical, default=NO_GROUP) -> int:
        import numpy as np

        if not canonical:
            return default
        h = np.uint64(_canonical_hash(tuple(canonical)))
        i = int(np.searchsorted(self.sorted, h))
        if i < len(self.sorted) and self.sorted[i] == h:
            return int(self.order[i])
        return default

    def __len__(self) -> int:
        return len(self.sorted)


class _OtherSplit:
    """The group ids of the splits other than ``split`` (``gid in forbidden``), from the index."""

    def __init__(self, index: GroupIndex, split: str):
        self.splits, self.code = index.splits, SPLITS.index(split)

    def __contains__(self, gid) -> bool:
        return gid != NO_GROUP and int(self.splits[gid]) != self.code


# -- writing --------------------------------------------------------------------------------------
def _pairs_schema(cfg: PairsConfig):
    import pyarrow as pa

    schema = [("anchor", pa.string()), ("positive", pa.string())]
    if cfg.hard_negatives:
        schema.append(("negative", pa.string()))
    schema.append(("group_id", pa.int64()))
    if cfg.hard_negatives:
        schema.append(("negative_group_id", pa.int64()))
    return schema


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


class _Shards(_Chunks):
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


class _TableWriter(_Chunks):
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


# -- the streaming build ----------------------------------------------------------------------------
def _members_file(tagsets_path, matcher: KeyMatcher, path: Path, batch_rows: int,
                  names: bool = False) -> tuple[int, int]:
    """Pass 1 over the corpus, in batches: every tagset with a relevant tag as one row of ``path``
    (its relevant subset in canonical order, its tags in their own order, its irrelevant subset as
    a tag string, its irrelevant ``name`` if ``names``, count, row number). Returns (tagsets read,
    tagsets without relevant tags)."""
    import pyarrow as pa

    from .extract import iter_tagset_batches

    strings = pa.list_(pa.string())
    writer = _TableWriter(path, [("rel_keys", strings), ("rel_values", strings), ("keys", strings),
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
            cols["donor"].append(_Donors.encode(irr.pairs) if len(irr) else None)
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

    from .extract_duckdb import _sql_string

    strings = pa.list_(pa.string())
    member_schema = [("group_id", pa.int64()), ("keys", strings), ("values", strings)]
    split_files = {s: _TableWriter(work / f"{s}.members.parquet", member_schema, rows_per_group=batch_rows)
                   for s in SPLITS}
    rel_tags = _TableWriter(work / "relevant_tags.parquet",
                            [("split", pa.string()), ("k", pa.string()), ("v", pa.string())], rows_per_group=batch_rows)
    groups_out = _TableWriter(groups_path, [("group_id", pa.int64()), ("relevant", pa.string()),
                                            ("members", pa.int64()), ("occurrences", pa.int64()),
                                            ("split", pa.string())], rows_per_group=shard_rows)
    salt = _mix64(cfg.seed)
    donors = {s: _BottomK(cfg.max_donors, salt ^ 1 ^ (i << 8)) for i, s in enumerate(SPLITS)}
    tags = {s: _BottomK(cfg.max_relevant_tags, salt ^ 2 ^ (i << 8)) for i, s in enumerate(SPLITS)}
    names = {s: _BottomK(cfg.max_names, salt ^ 3 ^ (i << 8)) for i, s in enumerate(SPLITS)}
    hashes, split_codes = array("Q"), bytearray()
    counts = {"groups": 0, "multi_member_groups": 0, **{f"{s}_groups": 0 for s in SPLITS}}

    query = f"""SELECT rel_keys, rel_values, keys, "values", donor, name, count FROM read_parquet({_sql_string(members)})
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
                split = _split_of(text, cfg.val_fraction, cfg.seed)
                counts[f"{split}_groups"] += 1
                hashes.append(_canonical_hash(canonical))
                split_codes.append(SPLITS.index(split))
                for col, val in zip(("group_id", "relevant", "split"), (gid, text, split)):
                    group_cols[col].append(val)
                for kk, vv in zip(rkeys, rvals):
                    tags[split].add(_Donors.encode(((kk, vv),)))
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
    from .extract_duckdb import _sql_string

    out: dict[str, dict[str, dict[str, int]]] = {s: {} for s in SPLITS}
    reader = con.execute(f"""
        SELECT split, k, v, n FROM (
            SELECT split, k, v, count(*) AS n FROM read_parquet({_sql_string(path)}) GROUP BY split, k, v)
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
                    yield Group(gid, Tagset(), _Members(keys, values), split=split)
                gid, keys, values = g, [], []
            keys.append(k)
            values.append(v)
    if gid is not None:
        yield Group(gid, Tagset(), _Members(keys, values), split=split)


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
    folder. ``generator`` (an :class:`~tagbert.irrelevant_tags.IrrelevantTagGenerator`) is used
    for ``generated_irrelevant`` / ``anchor_irrelevant``; the default generator uses every family.

    Streams in batches of ``batch_rows`` rows (the output does not depend on it); DuckDB runs
    under ``memory_limit`` (default 1GB) with ``threads`` and spills to ``temp_directory``
    (default: a temporary folder), where the intermediate files go too."""
    from . import extract_duckdb as ddb
    from .extract import open_tagsets

    cfg = cfg or PairsConfig()
    matcher = matcher or KeyMatcher.default()
    if generator is None and (cfg.generated_irrelevant or cfg.anchor_irrelevant):
        from .irrelevant_tags import IrrelevantTagGenerator

        generator = IrrelevantTagGenerator(matcher)
    from .io import check_replaceable, scratch_dir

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
                state = SplitState(_Donors(donors.items()),
                                   {k: _WeightedChoice(c) for k, c in values[split].items()}, _Tags(tags.items()),
                                   names.items())
                bounds[split] = {"donors": {"kept": len(state.donors), "seen": donors.seen},
                                 "relevant_tags": {"kept": len(state.relevant_tags), "seen": tags.seen},
                                 "values": {"kept": sum(len(c) for c in values[split].values())}}
                if cfg.swap_names:
                    bounds[split]["names"] = {"kept": len(state.names), "seen": names.seen}
                del values[split]
                out = _Shards(tmp, split, schema, cfg.shard_rows, cfg.row_group_rows)
                if counts[f"{split}_groups"]:
                    sampler = PairSampler([], matcher, cfg, index, _OtherSplit(index, split), generator,
                                          split=split, state=state)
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
