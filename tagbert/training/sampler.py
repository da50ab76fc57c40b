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

    def _random_batches(self, g: torch.Generator):
        """The epoch's random batches, unsorted: one permutation drawn from ``g`` now, cut into
        batches (a short last one dropped with ``drop_last``)."""
        perm = torch.randperm(self.n, generator=g).tolist()
        batches = [perm[s:s + self.batch_size] for s in range(0, self.n, self.batch_size)]
        if batches and len(batches[-1]) < self.batch_size and self.drop_last:
            batches.pop()
        return iter(batches)

    def _epoch_generator(self) -> torch.Generator:
        g = torch.Generator()
        g.manual_seed(self.seed + self.epoch)
        return g

    def __iter__(self):
        for batch in self._random_batches(self._epoch_generator()):
            yield sorted(batch, key=lambda i: self.lengths[i])


def rows_by_key(dataset, keys, min_rows: int = 1) -> dict[str, list[int]]:
    """Per key of ``keys``, the rows whose anchor has a tag with that key, for the keys with at
    least ``min_rows`` such rows (in ``keys`` order). Texts are ``key=value;key=value``; a value
    with ``;`` in it (``cuisine=pizza;burger``) leaves a piece without ``=``, which names no key.
    A text with an escape is read by ``tagbert.tags.parse``; the others, nearly all, by a plain
    split, which reads them the same and is 12x faster (0.28 s against 3.4 s for 50,000 anchors)."""
    from ..tags import parse

    def anchor_keys(text: str):
        if "\\" in text:
            return set(parse(text))
        return {k for k, eq, _ in (part.partition("=") for part in text.split(";")) if eq}

    wanted = set(keys)
    pools: dict[str, list[int]] = {k: [] for k in keys}
    anchors = dataset.with_format("arrow")[:]["anchor"].to_pylist() if len(dataset) else []
    for i, text in enumerate(anchors):
        for k in anchor_keys(text) & wanted:
            pools[k].append(i)
    return {k: rows for k, rows in pools.items() if len(rows) >= min_rows}


class ClassBatchSampler(LengthSortedBatchSampler):
    """``LengthSortedBatchSampler`` batches, of which a share ``share`` (``train.class_batches``)
    holds only rows whose anchor has one class key (``shop``, ``cuisine``, ``surface`` ...; the key
    drawn uniformly among those with a batch of rows). In a random batch of 128, two tagsets of one
    key with nothing else to tell them apart seldom meet, so the loss never asks the model to read
    a class value (issue 26: ``cuisine=thai`` against ``cuisine=kebab`` at cosine 1.000); in a
    class batch every other anchor is such a negative. The number of batches is as without class
    batches; the random batches walk one permutation, each key's rows another, renewed when used up."""

    def __init__(self, dataset, batch_size, drop_last, valid_label_columns=None, generator=None, seed=0,
                 share: float = 0.0, keys=None):
        super().__init__(dataset, batch_size=batch_size, drop_last=drop_last,
                         valid_label_columns=valid_label_columns, generator=generator, seed=seed)
        if keys is None:
            from ..relevance import class_keys

            keys = class_keys()
        self.share = share
        self.pools = rows_by_key(dataset, keys, min_rows=batch_size) if share > 0 else {}

    def __iter__(self):
        if not self.pools:
            yield from super().__iter__()
            return
        g = self._epoch_generator()
        random_batches = self._random_batches(g)
        keys = list(self.pools)
        walks = {k: [] for k in keys}  # each key's rows, in a fresh order whenever used up
        for _ in range(len(self)):
            if torch.rand(1, generator=g).item() < self.share:
                k = keys[int(torch.randint(len(keys), (1,), generator=g))]
                if len(walks[k]) < self.batch_size:
                    pool = self.pools[k]
                    walks[k] = [pool[i] for i in torch.randperm(len(pool), generator=g).tolist()]
                batch, walks[k] = walks[k][:self.batch_size], walks[k][self.batch_size:]
            else:
                batch = next(random_batches, None)
                if batch is None:
                    return
            yield sorted(batch, key=lambda i: self.lengths[i])


def with_class_batches(trainer_cls, share: float):
    """``trainer_cls`` (a sentence-transformers trainer) whose training batches come from
    ``ClassBatchSampler`` at ``share``; validation batches stay random, so the validation loss
    keeps its meaning across runs."""

    class ClassBatchTrainer(trainer_cls):
        def get_batch_sampler(self, dataset, batch_size, drop_last, valid_label_columns=None, generator=None,
                              seed=0):
            if dataset is not self.train_dataset:
                return super().get_batch_sampler(dataset, batch_size, drop_last, valid_label_columns, generator, seed)
            return ClassBatchSampler(dataset, batch_size, drop_last, valid_label_columns, generator, seed, share=share)

    return ClassBatchTrainer
