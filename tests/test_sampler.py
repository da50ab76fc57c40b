"""The training batch sampler: seeded random batches, rows sorted by length inside each batch."""
import random

from datasets import Dataset

from tagbert.training.sampler import LengthSortedBatchSampler, row_lengths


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
