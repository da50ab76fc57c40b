"""The linear-probe suite: logistic regression on frozen embeddings predicts road class, oneway,
lanes and crossing."""
from __future__ import annotations

import numpy as np

from ..tags import Tagset, serialize
from .edits import ROAD_CLASSES
from .metrics import unit


PATHS = ("footway", "cycleway", "path", "crossing", "pedestrian", "steps")


def probe_labels(ts: Tagset) -> dict[str, str | None]:
    hw = ts.get("highway")
    crossing = None
    if hw in PATHS:
        crossing = "crossing" if (hw == "crossing" or ts.get("footway") == "crossing"
                                  or ts.get("cycleway") == "crossing" or "crossing" in ts) else "not_crossing"
    return {
        "road_class": hw if hw in ROAD_CLASSES else None,
        "oneway": ts.get("oneway") if hw is not None and ts.get("oneway") in ("yes", "no") else None,
        "lanes": ts.get("lanes") if ts.get("lanes") in ("1", "2", "3", "4", "5", "6") else None,
        "crossing": crossing,
    }


def linear_probe_scores(embed, tagsets: list[Tagset], seed: int = 0, test_fraction: float = 0.3,
                        min_examples: int = 20) -> dict:
    from sklearn.linear_model import LogisticRegression

    texts = [serialize(t) for t in tagsets]
    labels = [probe_labels(t) for t in tagsets]
    emb = None
    out = {}
    rng = np.random.default_rng(seed)
    is_test = rng.random(len(texts)) < test_fraction   # fixed by seed, the same for every task/model
    for task in ("road_class", "oneway", "lanes", "crossing"):
        idx = np.array([i for i, lab in enumerate(labels) if lab[task] is not None])
        if len(idx) < min_examples:
            out[task] = {"n": int(len(idx))}
            continue
        if emb is None:
            emb = unit(embed(texts))
        y = np.array([labels[i][task] for i in idx])
        tr, te = idx[~is_test[idx]], idx[is_test[idx]]
        ytr, yte = y[~is_test[idx]], y[is_test[idx]]
        if len(set(ytr)) < 2 or len(te) == 0:
            out[task] = {"n": int(len(idx))}
            continue
        clf = LogisticRegression(max_iter=2000, C=10.0)
        clf.fit(emb[tr], ytr)
        vals, counts = np.unique(ytr, return_counts=True)
        out[task] = {"n": int(len(idx)), "test": int(len(te)), "accuracy": float(np.mean(clf.predict(emb[te]) == yte)),
                     "majority_accuracy": float(np.mean(yte == vals[np.argmax(counts)]))}
    return out
