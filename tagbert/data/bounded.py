"""Bounded-memory structures of the streaming pair build: a deterministic sample of at most
``cap`` items of a stream, and compact stores of tag pairs and of a group's members."""
from __future__ import annotations

from collections.abc import Sequence

from ..tags import Tagset, parse, serialize

_MASK64 = (1 << 64) - 1


def mix64(x: int) -> int:
    """splitmix64's finaliser: a fixed pseudo-random 64-bit number for each integer."""
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


class BottomK:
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
        h = mix64(self.seen ^ self.salt)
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


class Donors(Sequence):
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


class Tags(Donors):
    """Single tags kept as strings (see :class:`Donors`), read back as (key, value)."""

    def __getitem__(self, i):
        return super().__getitem__(i)[0]


class Members(Sequence):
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
