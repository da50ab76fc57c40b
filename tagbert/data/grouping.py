"""Relevant groups of the pair stage: unique tagsets grouped by their relevant subset, each
group's split (train or validation, by a hash of its relevant tags), and the compact index from a
relevant subset to its group id."""
from __future__ import annotations

import hashlib
from collections import defaultdict
from dataclasses import dataclass, field

from ..relevance import KeyMatcher
from ..runs import NO_GROUP
from ..splits import in_share
from ..tags import Tagset, serialize

SPLITS = ("train", "validation")


def split_of(canonical_text: str, val_fraction: float, seed: int) -> str:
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
        groups.append(Group(gid, rel, members, occ, split_of(text, val_fraction, seed)))
    return groups, dropped


def canonical_hash(canonical: tuple) -> int:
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
        h = np.uint64(canonical_hash(tuple(canonical)))
        i = int(np.searchsorted(self.sorted, h))
        if i < len(self.sorted) and self.sorted[i] == h:
            return int(self.order[i])
        return default

    def __len__(self) -> int:
        return len(self.sorted)


class OtherSplit:
    """The group ids of the splits other than ``split`` (``gid in forbidden``), from the index."""

    def __init__(self, index: GroupIndex, split: str):
        self.splits, self.code = index.splits, SPLITS.index(split)

    def __contains__(self, gid) -> bool:
        return gid != NO_GROUP and int(self.splits[gid]) != self.code
