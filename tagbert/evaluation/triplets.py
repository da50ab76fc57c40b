"""One-edit triplets on held-out groups: is an irrelevant edit closer than a meaningful one?

Uses the validation split of a pair dataset built with ``pairs.hard_negatives``: for each row,
``anchor`` vs ``positive`` differ only in irrelevant tags (or are two real members of one group),
``anchor`` vs ``negative`` differ in exactly one meaningful tag. Triplet accuracy is
P(cos(anchor, positive) > cos(anchor, negative)); the mean cosines say how far each edit moves.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .metrics import unit


def triplet_scores(anchors: np.ndarray, positives: np.ndarray, negatives: np.ndarray) -> dict:
    a, p, n = (unit(x, np.float64) for x in (anchors, positives, negatives))
    cos_ap, cos_an = np.einsum("ij,ij->i", a, p), np.einsum("ij,ij->i", a, n)
    return {"triplet_accuracy": float(np.mean(cos_ap > cos_an)), "mean_cos_irrelevant_edit": float(cos_ap.mean()),
            "mean_cos_meaningful_edit": float(cos_an.mean()), "triplets": int(len(a))}


def heldout_triplets(embed, pairs_dir: str | Path, *, max_rows: int = 2000, seed: int = 0) -> dict | None:
    """Triplet scores on up to ``max_rows`` validation rows; None when the pairs have no negatives."""
    import pyarrow.parquet as pq

    table = pq.read_table(Path(pairs_dir) / "validation.parquet")
    if "negative" not in table.column_names or table.num_rows == 0:
        return None
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(table.num_rows, size=min(max_rows, table.num_rows), replace=False))
    rows = table.take(idx)
    cols = [rows[c].to_pylist() for c in ("anchor", "positive", "negative")]
    emb = embed(cols[0] + cols[1] + cols[2])
    k = len(cols[0])
    return triplet_scores(emb[:k], emb[k:2 * k], emb[2 * k:])
