"""Class separation: do the values of one key stay apart when the tagset is only that tag?

For each key with word values (``shop``, ``amenity``, ``cuisine``, ``landuse``, ``surface``, ...),
the bare tagsets of its values (``amenity=pharmacy``, ``amenity=bar``, ...; ``cuisine`` on a
restaurant: ``amenity=restaurant;cuisine=thai``), and the pairwise cosine of their embeddings: the
mean, the share of pairs above 0.90 and 0.95, and the most confused pairs. A map model needs
``pharmacy`` and ``bar`` far apart; the one-edit triplets hide a collapse here, because an
irrelevant edit sits near 0.98, so a class change at 0.95 still counts as a win.

The values come from the iD tagging schema that ships with tagbert (``tagbert/resources/presets.json.gz``):
the presets whose only tag is ``key=value``, most used first (the presets' weights), and for keys
that are fields rather than presets (``cuisine``, ``surface``) the field's options in their
order. At most :data:`MAX_VALUES` per key.
"""
from __future__ import annotations

import numpy as np

# key -> the tags every tagset of its values carries (a cuisine is a restaurant's)
KEYS: dict[str, tuple[tuple[str, str], ...]] = {
    "shop": (), "amenity": (), "cuisine": (("amenity", "restaurant"),), "office": (), "craft": (),
    "healthcare": (), "leisure": (), "tourism": (), "man_made": (), "landuse": (), "natural": (),
    "surface": (("highway", "residential"),), "building": (), "highway": (), "barrier": (),
    "railway": (), "waterway": (),
}
MAX_VALUES = 60
THRESHOLDS = (0.90, 0.95)
WORST = 5


def class_values(presets=None, keys=KEYS, max_values: int = MAX_VALUES) -> dict[str, list[str]]:
    """The values of each key, as described in the module docstring."""
    from ..synth.presets import load_presets

    presets = presets if presets is not None else load_presets()
    weights: dict[str, dict[str, float]] = {k: {} for k in keys}
    options: dict[str, list[str]] = {k: [] for k in keys}
    for p in presets:
        if len(p.tags) == 1:
            (k, v), = p.tags.items()
            if k in weights and v != "*" and v not in ("yes", "no"):
                weights[k][v] = max(weights[k].get(v, 0.0), p.weight)
        for f in p.fields + p.more_fields:
            if f.key in options:
                options[f.key] += [o for o in f.options if o not in options[f.key] and o not in ("yes", "no")]
    out = {}
    for k in keys:
        ranked = sorted(weights[k], key=lambda v: (-weights[k][v], v))
        ranked += [o for o in options[k] if o not in weights[k]]
        if len(ranked) >= 2:
            out[k] = ranked[:max_values]
    return out


def class_texts(values: dict[str, list[str]], keys=KEYS) -> dict[str, list[str]]:
    from ..tags import serialize

    return {k: [serialize(list(keys[k]) + [(k, v)]) for v in vs] for k, vs in values.items()}


def class_separation_scores(embed, texts: dict[str, list[str]], values: dict[str, list[str]]) -> dict:
    """Per key: the number of values, the mean pairwise cosine, the share of distinct-value pairs
    above each threshold, and the :data:`WORST` most confused pairs (``a / b``, cosine)."""
    from .metrics import unit

    out = {}
    for k, ts in texts.items():
        e = unit(np.asarray(embed(ts), dtype=np.float32))
        cos = e @ e.T
        i, j = np.triu_indices(len(ts), 1)
        pair = cos[i, j]
        worst = np.argsort(-pair, kind="stable")[:WORST]
        out[k] = {"values": len(ts), "mean_cos": float(pair.mean()),
                  **{f"share_above_{t:.2f}": float((pair > t).mean()) for t in THRESHOLDS},
                  "most_confused": [[values[k][i[w]], values[k][j[w]], float(pair[w])] for w in worst]}
    return out
