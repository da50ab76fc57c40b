"""The sampling policy of the pair stage: for each group of a split, the (anchor, positive) pairs
(two members, or a member with only irrelevant tags changed) and the one-edit hard negatives, drawn
from the split's state (irrelevant-tag donors, values per key, relevant tags, names)."""
from __future__ import annotations

import functools
import random
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from ..config import PairsConfig
from ..relevance import KeyMatcher, class_keys
from ..runs import NO_GROUP
from ..tags import Tagset, serialize
from .grouping import Group
from .value_draws import WeightedChoice, neighbor_number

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
# the keys a class negative (``pairs.class_negatives``) edits: those that say what a feature is
# (tagbert.relevance.class_keys), and the road class. highway is not a class key for the tokenizer
# (its word-piece values already stay apart), but a class negative that could not edit it took the
# place of a one-edit negative that would have: in the eleventh release candidate (docs/history.md),
# whose class negatives edited class keys only, a road's edit fell on its surface and 16-20 % of
# highway value pairs went above cosine 0.90 (the release: 6 %).
CLASS_KEYS = frozenset(class_keys())
CLASS_EDIT_KEYS = CLASS_KEYS | {"highway"}
CLASS_ROWS_CAP = 8.0  # pairs.class_rows: at most this many extra rows per group and class key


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
        return cls(donors, {k: WeightedChoice(c) for k, c in values.items()}, relevant_tags, name_list)


class PairSampler:
    """Draws pairs (and one-edit hard negatives) for the groups of one split.

    ``known_groups`` maps a relevant subset's canonical form to its group id (``.get``) and
    ``forbidden_groups`` holds the other split's group ids (``in``). ``state`` (a
    :class:`SplitState`) defaults to the state of ``groups``; the streaming :func:`build_pairs`
    passes its own, with ``groups`` empty and the groups given to :meth:`sample_group` one by one,
    and their number as ``n_groups``.
    """

    def __init__(self, groups: list[Group], matcher: KeyMatcher, cfg: PairsConfig,
                 known_groups, forbidden_groups, generator=None, *, split: str | None = None,
                 state: SplitState | None = None, n_groups: int | None = None):
        self.groups, self.matcher, self.cfg, self.generator = groups, matcher, cfg, generator
        self.known_groups, self.forbidden = known_groups, forbidden_groups
        if split is None:
            split = groups[0].split if groups else ""
        self.rng = random.Random(f"{cfg.seed}:{split}")
        # donors of irrelevant tags, and the values seen with every meaningful key, in this split
        state = state or SplitState.of_groups(groups, matcher, names=bool(cfg.swap_names))
        self.donors, self.values, self.relevant_tags = state.donors, state.values, state.relevant_tags
        self.names = state.names
        # class_rows: extra class-negative rows per group of each class key, so that every key gets
        # class_rows x the split's groups rows (at most CLASS_ROWS_CAP per group and key)
        self.class_rates: dict[str, float] = {}
        if cfg.class_rows:
            n = len(groups) if n_groups is None else n_groups
            for k in CLASS_KEYS & set(self.values):
                if len(self.values[k].values) >= 2:  # cum[-1]: the groups seen with the key
                    self.class_rates[k] = min(CLASS_ROWS_CAP, cfg.class_rows * n / self.values[k].cum[-1])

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
        neighboring number with probability ``numeric_neighbors``, else to another value seen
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
                if rng.random() < self.cfg.numeric_neighbors:
                    v = neighbor_number(anchor[k], rng)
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

    def class_edit(self, anchor: Tagset, edit_keys: frozenset = CLASS_EDIT_KEYS) -> Tagset | None:
        """The anchor with the value of one of its ``edit_keys`` tags (:data:`CLASS_EDIT_KEYS`:
        ``shop``, ``amenity``, ``cuisine``, ``landuse``, ``surface``, ``highway`` ...) changed to
        another value seen with that key (weighted by count ** ``class_value_power``), and nothing
        else: ``shop=outdoor`` -> ``shop=furniture``, brand and name kept. None when the anchor has
        no such tag with another value seen."""
        keys = [k for k, _ in anchor.pairs if k in edit_keys and k in self.values]
        if not keys:
            return None
        k = self.rng.choice(keys)
        v = self.values[k].flattened(self.cfg.class_value_power).draw(self.rng, exclude=anchor[k])
        if v is None:
            return None
        return Tagset.from_valid_pairs([(kk, v if kk == k else vv) for kk, vv in anchor.pairs])

    def class_anchor(self, anchor: Tagset) -> Tagset:
        """With probability ``class_negative_brand``, the anchor with a generated brand bundle
        (``brand``, usually ``name`` and ``brand:wikidata``) added, so that a class negative also
        differs from it by one class value under a brand."""
        gen = self.generator
        if (not self.cfg.class_negative_brand or gen is None or "brand" not in gen.families
                or self.rng.random() >= self.cfg.class_negative_brand):
            return anchor
        tags = dict(anchor.pairs)
        for k, v in gen.family_tags("brand", self.rng, tags):
            tags.setdefault(k, v)
        return Tagset(list(tags.items()))

    def hard_negative(self, anchor: Tagset, edit=None) -> tuple[Tagset, int] | None:
        """A one-edit negative of ``anchor`` (``edit``: :meth:`one_edit`, or :meth:`class_edit`) and
        its group id, never a group of the other split; None when no edit is possible."""
        edit = edit or self.one_edit
        for _ in range(4):
            neg = edit(anchor)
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
            hn = None
            if cfg.hard_negatives:
                if cfg.class_negatives and rng.random() < cfg.class_negatives:  # no draw when off: same bytes
                    ca = self.class_anchor(a)
                    hn = self.hard_negative(ca, self.class_edit)
                    if hn is not None:
                        a = ca
                if hn is None:
                    hn = self.hard_negative(a)
                if hn is None:
                    continue  # no edit possible (a single tag with a single value seen)
            self.append_row(cols, g, a, p, hn)
        if cfg.class_rows and cfg.hard_negatives:  # no draw when off: same bytes
            # a member, not g.relevant: the streamed groups of build_pairs carry their members only
            for k in [k for k, _ in g.members[0].pairs if k in self.class_rates]:
                rate, edit = self.class_rates[k], functools.partial(self.class_edit, edit_keys=frozenset((k,)))
                for _ in range(int(rate) + (rng.random() < rate % 1)):
                    a, p = self.positive_pair(g)
                    ca = self.class_anchor(a)
                    hn = self.hard_negative(ca, edit)
                    if hn is not None:
                        self.append_row(cols, g, ca, p, hn)

    def append_row(self, cols: dict[str, list], g: Group, a: Tagset, p: Tagset, hn) -> None:
        if hn is not None:
            cols["negative"].append(serialize(hn[0], rng=self.rng))
            cols["negative_group_id"].append(hn[1])
        cols["anchor"].append(serialize(a, rng=self.rng))
        cols["positive"].append(serialize(p, rng=self.rng))
        cols["group_id"].append(g.group_id)

    def rows(self) -> dict[str, list]:
        cols = self.new_columns()
        for g in self.groups:
            self.sample_group(g, cols)
        return cols
