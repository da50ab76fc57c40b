"""The neighbors suite: faiss k-NN over all unique tagsets; the share of neighbors in the query's
relevant group, with its primary feature (key=value) and with its primary key. (The user-facing
``tagbert neighbors`` search is :mod:`tagbert.inference.index`.)"""
from __future__ import annotations

import numpy as np

from ..relevance import KeyMatcher
from ..tags import Tagset, serialize
from .metrics import knn, neighbor_shares, primary_feature


def neighbor_scores(embed, tagsets: list[Tagset], k: int = 10, matcher: KeyMatcher | None = None) -> dict:
    matcher = matcher or KeyMatcher.default()
    texts = [serialize(t) for t in tagsets]
    _, idx = knn(embed(texts), k)
    groups = [matcher.relevant_subset(t).canonical or None for t in tagsets]
    prim = [primary_feature(t) for t in tagsets]
    pkey = [p[0] if p else None for p in prim]
    size: dict = {}
    for g in groups:
        size[g] = size.get(g, 0) + 1
    best = [min(size[g] - 1, k) / k for g in groups if g is not None]
    return {f"same_group@{k}": neighbor_shares(idx, groups), f"same_primary_feature@{k}": neighbor_shares(idx, prim),
            f"same_primary_key@{k}": neighbor_shares(idx, pkey), "max_possible_same_group": float(np.mean(best)),
            "queries": len(texts)}
