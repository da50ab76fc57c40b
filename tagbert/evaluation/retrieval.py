"""The retrieval suite: held-out members as queries; corpus = held-out members + validation-pair
positives and one-edit negatives; relevant = same relevant subset. MRR@10, nDCG@10, Recall@1/10."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..relevance import KeyMatcher
from ..tags import Tagset, parse, serialize
from .run_data import RunData
from .metrics import retrieval_metrics, unit


@dataclass
class RetrievalSet:
    docs: list[str]
    keys: list[tuple]
    queries: list[int]        # indices into docs


def build_retrieval(data: RunData, matcher: KeyMatcher | None = None, variants_per_group: int = 3,
                    negatives_per_group: int = 3) -> RetrievalSet:
    matcher = matcher or KeyMatcher.default()
    seen: dict[Tagset, int] = {}
    docs, keys = [], []

    def add(ts: Tagset) -> int:
        if ts not in seen:
            rel = matcher.relevant_subset(ts)
            if not len(rel):
                return -1
            seen[ts] = len(docs)
            docs.append(serialize(ts))
            keys.append(rel.canonical)
        return seen[ts]

    queries = [add(ts) for ts in data.heldout]
    per_pos: dict[int, int] = {}
    per_neg: dict[int, int] = {}
    for row in data.validation_pairs:
        g = row["group_id"]
        for col, counter, cap in (("positive", per_pos, variants_per_group), ("negative", per_neg, negatives_per_group)):
            text = row.get(col)
            if text is None or counter.get(g, 0) >= cap:
                continue
            ts = parse(text)
            if ts in seen:
                continue
            if add(ts) >= 0:
                counter[g] = counter.get(g, 0) + 1
    return RetrievalSet(docs, keys, [q for q in queries if q >= 0])


def retrieval_scores(embed, rs: RetrievalSet, k: int = 10) -> dict:
    e = unit(embed(rs.docs))
    q = np.asarray(rs.queries)
    scores = e[q] @ e.T
    keys = np.array([hash(kk) for kk in rs.keys])
    relevant = keys[q][:, None] == keys[None, :]
    exclude = np.zeros_like(relevant)
    exclude[np.arange(len(q)), q] = True
    out = retrieval_metrics(scores, relevant, exclude=exclude, k=k)
    out["corpus"] = len(rs.docs)
    return out
