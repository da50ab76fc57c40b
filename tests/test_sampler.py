"""The training batch sampler: seeded random batches, rows sorted by length inside each batch."""
import random

from datasets import Dataset

from tagbert.tags import serialize
from tagbert.training.sampler import ClassBatchSampler, LengthSortedBatchSampler, row_lengths, rows_by_key


def _dataset(n: int, seed: int = 0, negatives: bool = True) -> Dataset:
    rng = random.Random(seed)
    word = lambda: "".join(rng.choice("abcäö北🚲;=") for _ in range(rng.randint(1, 40)))
    cols = {"anchor": [word() for _ in range(n)], "positive": [word() for _ in range(n)]}
    if negatives:
        cols["negative"] = [word() for _ in range(n)]
    cols["label"] = list(range(n))
    return Dataset.from_dict(cols)


def _naive(ds: Dataset) -> list[int]:
    cols = [list(ds[c]) for c in ("anchor", "positive", "negative") if c in ds.column_names]
    return [max(len(col[i]) for col in cols) for i in range(len(ds))]


def test_row_lengths_are_the_longest_text_in_characters():
    ds = _dataset(300)
    assert row_lengths(ds) == _naive(ds)
    assert row_lengths(_dataset(50, negatives=False)) == _naive(_dataset(50, negatives=False))
    picked = ds.shuffle(seed=3).select(range(0, 300, 7))  # an indices mapping over the table
    assert row_lengths(picked) == _naive(picked)
    assert row_lengths(ds.select([])) == []


def test_batches_are_seeded_permutations_sorted_by_length():
    ds = _dataset(103)
    s = LengthSortedBatchSampler(ds, batch_size=10, drop_last=True, seed=5)
    batches = list(s)
    assert len(batches) == len(s) == 10
    rows = [i for b in batches for i in b]
    assert len(set(rows)) == 100  # a permutation, the last 3 rows dropped
    lengths = row_lengths(ds)
    assert all([lengths[i] for i in b] == sorted(lengths[i] for i in b) for b in batches)
    assert batches == list(LengthSortedBatchSampler(ds, batch_size=10, drop_last=True, seed=5))
    s.set_epoch(1)
    assert list(s) != batches  # a fresh permutation per epoch
    assert len(LengthSortedBatchSampler(ds, batch_size=10, drop_last=False)) == 11


def _tagged(n: int, seed: int = 0) -> Dataset:
    """Anchors of shops, restaurants with cuisines, and roads: ``key=value`` texts."""
    rng = random.Random(seed)
    anchors = []
    for i in range(n):
        kind = rng.choice(["shop", "cuisine", "road"])
        if kind == "shop":
            anchors.append(f"shop={rng.choice(['books', 'bakery', 'toys'])};name=S{i}")
        elif kind == "cuisine":  # a value with ";" in it, and a piece without "="
            anchors.append(f"amenity=restaurant;cuisine=pizza;burger;name=R{i}")
        else:
            anchors.append(f"highway=primary;lanes={rng.randint(1, 4)};opening_hours=Mo 9:00; PH off")
    return Dataset.from_dict({"anchor": anchors, "positive": anchors, "label": list(range(n))})


def test_rows_by_key_reads_the_anchor_keys():
    ds = _tagged(60)
    anchors = list(ds["anchor"])
    pools = rows_by_key(ds, ["shop", "cuisine", "amenity", "highway", "surface"])
    assert set(pools) == {"shop", "cuisine", "amenity", "highway"}  # no anchor has surface
    assert pools["shop"] == [i for i, a in enumerate(anchors) if a.startswith("shop=")]
    assert pools["cuisine"] == pools["amenity"] == [i for i, a in enumerate(anchors) if "cuisine" in a]
    assert " PH off" not in rows_by_key(ds, [" PH off"])  # a piece of a value names no key
    escaped = serialize({"name": "Joe;shop=books", "amenity": "bar"})  # 'name=Joe\\;shop=books;amenity=bar'
    assert set(rows_by_key(Dataset.from_dict({"anchor": [escaped]}), ["shop", "amenity"])) == {"amenity"}
    small = rows_by_key(ds, ["shop", "highway"], min_rows=len(pools["shop"]) + 1)
    assert "shop" not in small or len(pools["highway"]) > len(pools["shop"])


def test_class_batches_hold_one_key_and_keep_the_batch_count():
    ds = _tagged(400)
    pools = rows_by_key(ds, ["shop", "cuisine"])
    every = ClassBatchSampler(ds, batch_size=16, drop_last=True, seed=3, share=1.0, keys=["shop", "cuisine"])
    batches = list(every)
    assert len(batches) == len(every) == 25
    assert all(set(b) <= set(pools["shop"]) or set(b) <= set(pools["cuisine"]) for b in batches)
    assert all(len(set(b)) == 16 for b in batches)  # no row twice in a batch
    assert {tuple(sorted(set(b) & set(pools["shop"]))) != () for b in batches} == {True, False}  # both keys drawn
    lengths = row_lengths(ds)
    assert all([lengths[i] for i in b] == sorted(lengths[i] for i in b) for b in batches)
    assert batches == list(ClassBatchSampler(ds, batch_size=16, drop_last=True, seed=3, share=1.0,
                                             keys=["shop", "cuisine"]))

    half = list(ClassBatchSampler(ds, batch_size=16, drop_last=True, seed=3, share=0.5, keys=["shop", "cuisine"]))
    one_key = sum(set(b) <= set(pools["shop"]) or set(b) <= set(pools["cuisine"]) for b in half)
    assert 5 <= one_key <= 20  # about half (a random batch of 16 from three kinds is almost never one key)

    plain = LengthSortedBatchSampler(ds, batch_size=16, drop_last=True, seed=3)
    assert list(ClassBatchSampler(ds, batch_size=16, drop_last=True, seed=3, share=0.0)) == list(plain)
    # a key with fewer rows than a batch is never a class batch: here none has enough, so all are random
    assert list(ClassBatchSampler(ds, batch_size=200, drop_last=True, seed=3, share=1.0, keys=["shop"])) == \
        list(LengthSortedBatchSampler(ds, batch_size=200, drop_last=True, seed=3))
