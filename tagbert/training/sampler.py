"""The training batch sampler (a module of its own: the trainer pickles its arguments, so the
class must be importable by name)."""
from __future__ import annotations

import math

import torch
from sentence_transformers.base.sampler import DefaultBatchSampler


def row_lengths(dataset) -> list[int]:
    """Per row, the length in characters of its longest text (anchor, positive, negative).

    Computed in Arrow over whole columns: indexing a ``datasets`` column row by row took 30 s
    for the 86k bundled training pairs, at every start of a run."""
    import pyarrow.compute as pc

    text_cols = [c for c in ("anchor", "positive", "negative") if c in dataset.column_names]
    if not text_cols or len(dataset) == 0:
        return [0] * len(dataset)
    table = dataset.with_format("arrow")[:]  # the rows in dataset order (select/shuffle applied)
    lengths = [pc.utf8_length(table[c]) for c in text_cols]
    longest = lengths[0] if len(lengths) == 1 else pc.max_element_wise(*lengths)
    return longest.to_pylist()


class LengthSortedBatchSampler(DefaultBatchSampler):
    """Random batches (a fresh permutation per epoch, from ``seed + epoch``), each batch's rows
    ordered by text length. The loss does not depend on the order inside a batch, but the cached
    loss embeds consecutive mini-batches and trims their shared padding, so sorted rows make every
    mini-batch about as long as its longest member instead of the batch's longest."""

    def __init__(self, dataset, batch_size, drop_last, valid_label_columns=None, generator=None, seed=0):
        super().__init__(dataset, batch_size=batch_size, drop_last=drop_last,
                         valid_label_columns=valid_label_columns, generator=generator, seed=seed)
        self.lengths = row_lengths(dataset)
        self.n = len(dataset)

    def __len__(self) -> int:
        return self.n // self.batch_size if self.drop_last else math.ceil(self.n / self.batch_size)

    def __iter__(self):
        g = torch.Generator()
        g.manual_seed(self.seed + self.epoch)
        perm = torch.randperm(self.n, generator=g).tolist()
        for start in range(0, self.n, self.batch_size):
            batch = perm[start:start + self.batch_size]
            if len(batch) < self.batch_size and self.drop_last:
                return
            yield sorted(batch, key=lambda i: self.lengths[i])
