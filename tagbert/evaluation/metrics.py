"""Small, tested metric functions shared by the ``tagbert eval`` suites.

Ties are never wins: where scores are equal, relevant documents rank after irrelevant ones, so a
constant model scores 0 wherever an irrelevant document exists (as in ``triplets.triplet_scores``).
"""
from __future__ import annotations

import numpy as np

from ..inference.embedding import unit  # noqa: F401 (the evaluators' unit vectors are the index's)
from ..tags import Tagset

PRIMARY_KEYS = ("highway", "railway", "waterway", "aeroway", "aerialway", "amenity", "shop", "tourism",
                "leisure", "office", "craft", "healthcare", "emergency", "public_transport", "man_made",
                "power", "barrier", "historic", "military", "building", "landuse", "natural", "place",
                "boundary", "route", "entrance", "crossing", "traffic_sign")


def paired_cosine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", unit(a).astype(np.float64), unit(b).astype(np.float64))


def primary_feature(ts: Tagset) -> tuple[str, str] | None:
    """The main ``(key, value)`` of a tagset: the first of PRIMARY_KEYS it has."""
    for k in PRIMARY_KEYS:
        if k in ts:
            return k, ts[k]
    return None


def retrieval_metrics(scores: np.ndarray, relevant: np.ndarray, *, exclude: np.ndarray | None = None,
                      k: int = 10) -> dict:
    """``scores`` (q, n) query-document similarities, ``relevant`` (q, n) bool, ``exclude`` (q, n)
    bool (documents never ranked for that query, e.g. the query itself). Binary relevance;
    Recall@k = share of a query's relevant documents in its top k; nDCG@k with ideal DCG over
    min(|relevant|, k). Queries without a relevant document are skipped and counted."""
    scores = np.asarray(scores, dtype=np.float64)
    relevant = np.asarray(relevant, dtype=bool)
    if exclude is not None:
        relevant = relevant & ~exclude
    mrr, ndcg, r1, rk, n = [], [], [], [], 0
    discounts = 1.0 / np.log2(np.arange(2, k + 2))
    for i in range(scores.shape[0]):
        rel = relevant[i]
        n_rel = int(rel.sum())
        if n_rel == 0:
            continue
        s = scores[i].copy()
        keep = np.ones(len(s), bool) if exclude is None else ~exclude[i]
        idx = np.flatnonzero(keep)
        order = idx[np.lexsort((rel[idx].astype(np.int8), -s[idx]))][:k]  # ties: irrelevant first
        hits = rel[order]
        first = np.flatnonzero(hits)
        mrr.append(1.0 / (first[0] + 1) if len(first) else 0.0)
        ndcg.append(float((hits * discounts[:len(hits)]).sum() / discounts[:min(n_rel, k)].sum()))
        r1.append(float(hits[:1].sum()) / n_rel)
        rk.append(float(hits.sum()) / n_rel)
        n += 1
    mean = (lambda v: float(np.mean(v)) if v else float("nan"))
    return {f"mrr@{k}": mean(mrr), f"ndcg@{k}": mean(ndcg), "recall@1": mean(r1), f"recall@{k}": mean(rk),
            "queries": n, "queries_without_relevant": int(scores.shape[0] - n)}


def neighbor_shares(neighbors: np.ndarray, labels: list, query_labels: list | None = None) -> float:
    """Mean over queries of the share of its neighbors (``neighbors`` (q, k) indices into
    ``labels``, -1 = none) whose label equals the query's; queries with label None are skipped."""
    query_labels = labels if query_labels is None else query_labels
    shares = []
    for qi, row in enumerate(neighbors):
        ql = query_labels[qi]
        if ql is None:
            continue
        valid = [j for j in row if j >= 0]
        shares.append(sum(labels[j] == ql for j in valid) / len(row) if len(row) else 0.0)
    return float(np.mean(shares)) if shares else float("nan")


def knn(emb: np.ndarray, k: int, queries: np.ndarray | None = None, *, exclude_self: bool = True):
    """Cosine k nearest neighbors with a faiss inner-product index over unit vectors. With
    ``exclude_self`` (queries are the corpus rows), each row's own index is removed.
    Returns (scores (q, k), indices (q, k))."""
    import faiss

    x = np.ascontiguousarray(unit(emb))
    q = x if queries is None else np.ascontiguousarray(unit(queries))
    index = faiss.IndexFlatIP(x.shape[1])
    index.add(x)
    extra = 1 if exclude_self else 0
    kk = min(k + extra, len(x))
    d, i = index.search(q, kk)
    if not exclude_self:
        return d[:, :k], i[:, :k]
    out_d, out_i = np.full((len(q), k), np.nan, np.float32), np.full((len(q), k), -1, np.int64)
    for r in range(len(q)):
        keep = [c for c in range(kk) if i[r, c] != r][:k]
        out_d[r, :len(keep)], out_i[r, :len(keep)] = d[r, keep], i[r, keep]
    return out_d, out_i
