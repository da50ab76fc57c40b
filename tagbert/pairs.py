"""Relevant-tag positive pairs: group unique tagsets by their relevant subset, draw (anchor,
positive) pairs per group, split by group into train and validation.

Two tagsets are a positive pair when their relevant subsets are equal and only irrelevant tags
(names, contact data, import IDs) differ. A city extract has mostly one-member groups, so for
those the positive is synthesised by changing only irrelevant tags: some are dropped and others
are transplanted from real tagsets of the same split. Every text is written with its tags in a
fresh random order, so the model learns that order does not matter.

Outputs (a folder): ``train.parquet`` and ``validation.parquet`` (columns ``anchor``,
``positive``, [``negative``,] ``group_id``, [``negative_group_id``]), ``groups.parquet`` (one row
per group: ``group_id``, ``relevant`` text, ``members``, ``occurrences``, ``split``) and
``meta.json`` (counts and the config). Same input, config and seed give byte-identical files.
"""
from __future__ import annotations

import json
import random
import re
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .config import PairsConfig
from .errors import InputError
from .io import atomic_path
from .relevance import KeyMatcher
from .splits import in_share
from .tags import Tagset, serialize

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


class PairSampler:
    """Draws pairs (and one-edit hard negatives) for the groups of one split."""

    def __init__(self, groups: list[Group], matcher: KeyMatcher, cfg: PairsConfig,
                 known_groups: dict[tuple, int], forbidden_groups: set[int], generator=None):
        self.groups, self.matcher, self.cfg, self.generator = groups, matcher, cfg, generator
        self.known_groups, self.forbidden = known_groups, forbidden_groups
        self.rng = random.Random(f"{cfg.seed}:{groups[0].split if groups else ''}")
        # donors of irrelevant tags, and the values seen with every meaningful key, in this split
        self.donors: list[tuple[tuple[str, str], ...]] = []
        values: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        self.relevant_tags: list[tuple[str, str]] = []
        self.names: list[str] = []   # every name of the split, as often as it occurs
        for g in groups:
            for m in g.members:
                irr = matcher.irrelevant_subset(m)
                if len(irr):
                    self.donors.append(irr.pairs)
                if cfg.swap_names and "name" in irr:
                    self.names.append(irr["name"])
            for k, v in g.relevant.pairs:
                values[k][v] += 1
                self.relevant_tags.append((k, v))
        self.values = {k: _WeightedChoice(c) for k, c in values.items()}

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
                    return Tagset([(kk, v if kk == k else vv) for kk, vv in anchor.pairs])
        if r < 0.8 and len(relevant) >= 2:
            [k] = rng.choices(relevant, weights)
            return Tagset([(kk, vv) for kk, vv in anchor.pairs if kk != k])
        for _ in range(8):
            k, v = self.relevant_tags[rng.randrange(len(self.relevant_tags))]
            if k not in anchor:
                return Tagset(list(anchor.pairs) + [(k, v)])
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

    def rows(self) -> dict[str, list]:
        cfg, rng = self.cfg, self.rng
        cols: dict[str, list] = {"anchor": [], "positive": [], "group_id": []}
        if cfg.hard_negatives:
            cols["negative"], cols["negative_group_id"] = [], []
        for g in self.groups:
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


def _write_parquet(table, path: Path) -> None:
    import pyarrow.parquet as pq

    pq.write_table(table, path, compression="zstd")


def build_pairs(tagsets_path: str | Path, out_dir: str | Path, cfg: PairsConfig | None = None,
                matcher: KeyMatcher | None = None, *, generator=None) -> dict:
    """Read an extract (or a corpus), group, sample pairs, split by group, write the pair dataset
    folder. ``generator`` (an :class:`~tagbert.irrelevant_tags.IrrelevantTagGenerator`) is used
    for ``generated_irrelevant`` / ``anchor_irrelevant``; the default generator uses every family."""
    import pyarrow as pa

    from .extract import iter_tagsets, read_tagsets

    cfg = cfg or PairsConfig()
    matcher = matcher or KeyMatcher.default()
    if generator is None and (cfg.generated_irrelevant or cfg.anchor_irrelevant):
        from .irrelevant_tags import IrrelevantTagGenerator

        generator = IrrelevantTagGenerator(matcher)
    tagsets = list(iter_tagsets(read_tagsets(tagsets_path)))
    groups, dropped = group_tagsets(tagsets, matcher, val_fraction=cfg.val_fraction, seed=cfg.seed)
    if not groups:
        raise InputError(f"{tagsets_path}: no tagset has a relevant tag; nothing to pair")
    known = {g.relevant.canonical: g.group_id for g in groups}
    by_split = {s: [g for g in groups if g.split == s] for s in SPLITS}
    report = {"tagsets": len(tagsets), "dropped_no_relevant_tags": dropped, "groups": len(groups),
              "multi_member_groups": sum(len(g.members) >= 2 for g in groups)}
    tables = {}
    for split in SPLITS:
        other = {g.group_id for s in SPLITS if s != split for g in by_split[s]}
        cols = PairSampler(by_split[split], matcher, cfg, known, other, generator).rows() if by_split[split] else {
            "anchor": [], "positive": [], "group_id": []}
        schema = [("anchor", pa.string()), ("positive", pa.string())]
        if cfg.hard_negatives:
            schema.append(("negative", pa.string()))
            cols.setdefault("negative", [])
        schema.append(("group_id", pa.int64()))
        if cfg.hard_negatives:
            schema.append(("negative_group_id", pa.int64()))
            cols.setdefault("negative_group_id", [])
        tables[split] = pa.table({n: pa.array(cols[n], t) for n, t in schema})
        report[f"{split}_groups"] = len(by_split[split])
        report[f"{split}_pairs"] = tables[split].num_rows
    if tables["train"].num_rows == 0:
        raise InputError("no training pairs: every group fell in the validation split; lower val_fraction")
    groups_table = pa.table({
        "group_id": pa.array([g.group_id for g in groups], pa.int64()),
        "relevant": [serialize(g.relevant, sort=True) for g in groups],
        "members": pa.array([len(g.members) for g in groups], pa.int64()),
        "occurrences": pa.array([g.occurrences for g in groups], pa.int64()),
        "split": [g.split for g in groups],
    })
    meta = {"source": str(tagsets_path), "config": asdict(cfg), "irrelevant_patterns": len(matcher), **report}
    with atomic_path(out_dir, is_dir=True) as tmp:
        for split, table in tables.items():
            _write_parquet(table, tmp / f"{split}.parquet")
        _write_parquet(groups_table, tmp / "groups.parquet")
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    report["output"] = str(out_dir)
    return report


def load_pairs(pairs_dir: str | Path, split: str = "train"):
    """The pair dataset split as a Hugging Face ``datasets.Dataset``."""
    from datasets import Dataset

    path = Path(pairs_dir) / f"{split}.parquet"
    if not path.is_file():
        raise InputError(f"{pairs_dir}: no {split}.parquet; run 'tagbert pairs' first")
    return Dataset.from_parquet(str(path))
