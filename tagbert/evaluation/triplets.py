"""One-edit triplets on held-out groups: is an irrelevant edit closer than a meaningful one?

Uses the validation split of a pair dataset built with ``pairs.hard_negatives``: for each row,
``anchor`` vs ``positive`` differ only in irrelevant tags (or are two real members of one group),
``anchor`` vs ``negative`` differ in exactly one meaningful tag. Triplet accuracy is
P(cos(anchor, positive) > cos(anchor, negative)); the mean cosines say how far each edit moves.

:func:`heldout_triplets` scores an ``embed`` function once; :func:`heldout_triplet_evaluator` is
the same triplets as a sentence-transformers evaluator, for ``SentenceTransformerTrainer(evaluator=...)``
to log at every evaluation step.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from sentence_transformers.sentence_transformer.evaluation import SentenceEvaluator

from .metrics import unit


def triplet_scores(anchors: np.ndarray, positives: np.ndarray, negatives: np.ndarray) -> dict:
    a, p, n = (unit(x, np.float64) for x in (anchors, positives, negatives))
    cos_ap, cos_an = np.einsum("ij,ij->i", a, p), np.einsum("ij,ij->i", a, n)
    return {"triplet_accuracy": float(np.mean(cos_ap > cos_an)), "mean_cos_irrelevant_edit": float(cos_ap.mean()),
            "mean_cos_meaningful_edit": float(cos_an.mean()), "triplets": int(len(a))}


class HeldoutTripletEvaluator(SentenceEvaluator):
    """Triplet scores of fixed (anchor, positive, negative) texts. As a sentence-transformers
    evaluator, ``__call__(model)`` returns the scores prefixed with ``name`` (``heldout_triplets_
    triplet_accuracy``, the primary metric, ``..._mean_cos_irrelevant_edit``, ``..._mean_cos_
    meaningful_edit``, ``..._triplets``), which the trainer logs as ``eval_<that>``."""

    def __init__(self, anchors: list[str], positives: list[str], negatives: list[str], *,
                 name: str = "heldout_triplets", batch_size: int = 256):
        super().__init__()
        self.anchors, self.positives, self.negatives = list(anchors), list(positives), list(negatives)
        self.name, self.batch_size = name, batch_size
        self.primary_metric = "triplet_accuracy"

    def scores(self, embed) -> dict:
        """:func:`triplet_scores` under ``embed(list[str]) -> (n, d)``, one call for all texts."""
        emb = embed(self.anchors + self.positives + self.negatives)
        k = len(self.anchors)
        return triplet_scores(emb[:k], emb[k:2 * k], emb[2 * k:])

    def __call__(self, model, output_path: str | None = None, epoch: int = -1, steps: int = -1) -> dict:
        def embed(texts):
            return model.encode(texts, batch_size=self.batch_size, convert_to_numpy=True, show_progress_bar=False)

        metrics = self.prefix_name_to_metrics(self.scores(embed), self.name)
        self.store_metrics_in_model_card_data(model, metrics, epoch, steps)
        return metrics


def heldout_triplet_evaluator(pairs_dir: str | Path, *, max_rows: int = 2000, seed: int = 0,
                              name: str = "heldout_triplets", batch_size: int = 256) -> HeldoutTripletEvaluator | None:
    """The evaluator of up to ``max_rows`` validation rows of ``pairs_dir`` (drawn by ``seed``;
    -1: all of them, in order); None when the pairs have no negatives."""
    from ..data.pairs import read_pairs

    table = read_pairs(pairs_dir, "validation")
    if "negative" not in table.column_names or table.num_rows == 0:
        return None
    if 0 <= max_rows < table.num_rows:
        rng = np.random.default_rng(seed)
        table = table.take(np.sort(rng.choice(table.num_rows, size=max_rows, replace=False)))
    anchors, positives, negatives = (table[c].to_pylist() for c in ("anchor", "positive", "negative"))
    return HeldoutTripletEvaluator(anchors, positives, negatives, name=name, batch_size=batch_size)


def heldout_triplets(embed, pairs_dir: str | Path, *, max_rows: int = 2000, seed: int = 0) -> dict | None:
    """Triplet scores on up to ``max_rows`` validation rows; None when the pairs have no negatives."""
    evaluator = heldout_triplet_evaluator(pairs_dir, max_rows=max_rows, seed=seed)
    return None if evaluator is None else evaluator.scores(embed)
