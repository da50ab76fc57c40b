"""The in-context value side term (issue 37, ``train.context_values``): every training step, a few
dozen of the run's own training tagsets that carry one class key, each contrasted against the
same relevant tags with the key set to other values of the key.

The bare-value term (:mod:`tagbert.training.bare_values`) contrasts class tags alone. In a real
tagset the class tag is one of many (``amenity=restaurant;cuisine=thai;opening_hours=…;
outdoor_seating=yes``) and in-batch negatives almost never differ from it in that tag alone, so
nothing teaches the encoder to keep it heard. Here each row's

* anchor is a base's relevant tags plus 1-10 generated irrelevant tags (the run's withheld
  families excluded, as in its pairs), in shuffled order;
* positive is the base's relevant tags alone;
* hard negatives are the positive with the key at ``negatives`` other values, drawn uniformly over
  the key's values (near-synonyms of the own value left out); with ``alike`` (``train.context_alike``)
  that share of them is drawn uniformly among the own value's :data:`ALIKE_TOP` values whose
  tagsets carry the most similar other keys (:meth:`ContextValueBatches.alike_values`: a
  restaurant's are ``fast_food``, ``cafe``, ``ice_cream``, ``pub``, ``bar``, ...). A key with a
  hundred values otherwise almost never shows a restaurant its ``cafe`` or ``bar`` twin, the values
  that share its ``cuisine`` and ``outdoor_seating`` and that it is measured against.

With ``roads`` (``train.context_roads``), ``highway`` is one more key (its values: those of at
least :data:`ROAD_MIN_COUNT` bases), and every base with a number among its relevant tags
(``lanes=2``, ``maxspeed=50``, ``capacity=20``) gets one more negative with one such number moved to
a neighbour (:func:`~tagbert.data.value_draws.neighbor_number`): a term that only contrasted class
values would let the numbers of a road fade (measured: docs/history.md).

The term is InfoNCE of each anchor over every positive and negative of the step at ``train.scale``;
a column whose text is the anchor's own positive text (two bases can differ only in the key) is
masked. The bases are the relevant subsets of the run's tagsets outside its validation groups, and
the values are those of the presets the run trained on (:func:`~.bare_values.trained_class_values`),
so the held-out suites stay unseen.
"""
from __future__ import annotations

import random
from collections import Counter
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from ..config import RunConfig
from ..relevance import KeyMatcher
from ..tags import Tagset, serialize

ROAD_KEY = "highway"
ROAD_MIN_COUNT = 20
ALIKE_TOP = 8
ALIKE_MIN_BASES = 5


def training_bases(run_root: str | Path, matcher: KeyMatcher) -> list[Tagset]:
    """The distinct relevant subsets of a run's tagsets, its validation groups left out."""
    from ..evaluation.run_data import load_run

    data = load_run(run_root, matcher)
    held = {matcher.relevant_subset(ts).canonical for ts in data.heldout}
    bases = (matcher.relevant_subset(ts) for ts in data.tagsets)
    return list(dict.fromkeys(b for b in bases if len(b) and b.canonical not in held))


class ContextValueBatches:
    """Draws the term's texts, one step at a time (``seed``: a stream of its own)."""

    def __init__(self, cfg: RunConfig, matcher: KeyMatcher, size: int, negatives: int, *, bases,
                 seed: int = 0, values=None, roads: bool = False, alike: float = 0.0):
        from ..evaluation.value_identification import value_synonyms
        from ..synth.irrelevant import IrrelevantTagGenerator
        from .bare_values import trained_class_values

        values = dict(values if values is not None else trained_class_values(cfg, matcher))
        bases = list(bases)
        if roads:
            counts = Counter(b[ROAD_KEY] for b in bases if ROAD_KEY in b)
            values[ROAD_KEY] = [v for v, n in counts.most_common() if n >= ROAD_MIN_COUNT]
        self.roads = roads
        self.values = {k: vs for k, vs in values.items() if len(vs) >= 2}
        known = {k: set(vs) for k, vs in self.values.items()}
        self.by_key: dict[str, list[Tagset]] = {}
        for b in bases:
            for key in known:
                if b.get(key) in known[key]:
                    self.by_key.setdefault(key, []).append(b)
        self.keys = sorted(self.by_key)
        self.alike_share = float(alike)
        self.alike = {key: self.alike_values(key) for key in self.keys} if alike > 0 else {}
        self.size, self.negatives = int(size), int(negatives)
        self.synonyms = value_synonyms()
        self.gen = IrrelevantTagGenerator(matcher, exclude_families=cfg.data.heldout_families,
                                          value_word_names=cfg.data.value_word_names)
        self.rng = random.Random(f"{seed}:context_values")

    def alike_values(self, key: str) -> dict[str, list[str]]:
        """For each value of ``key`` with at least :data:`ALIKE_MIN_BASES` bases, its
        :data:`ALIKE_TOP` values whose bases carry the most similar other keys: the cosine of
        the values' key profiles (the share of a value's bases that carry each other key, times
        the key's inverse document frequency over the values)."""
        rows = self.by_key.get(key, [])
        sizes = Counter(b[key] for b in rows)
        vals = sorted(v for v, n in sizes.items() if n >= ALIKE_MIN_BASES)
        cols = sorted({k for b in rows for k in b if k != key})
        vi, ki = {v: i for i, v in enumerate(vals)}, {k: i for i, k in enumerate(cols)}
        counts = np.zeros((len(vals), len(cols)))
        for b in rows:
            if b[key] in vi:
                for k in b:
                    if k != key:
                        counts[vi[b[key]], ki[k]] += 1
        idf = np.log((1 + len(vals)) / (1 + (counts > 0).sum(0))) + 1
        prof = counts / np.array([sizes[v] for v in vals], dtype=float)[:, None] * idf
        prof /= np.linalg.norm(prof, axis=1, keepdims=True) + 1e-12
        sim = prof @ prof.T
        np.fill_diagonal(sim, 0.0)
        return {v: [vals[j] for j in np.argsort(-sim[i], kind="stable")[:ALIKE_TOP] if sim[i, j] > 0]
                for i, v in enumerate(vals)}

    def _others(self, key: str, own: str) -> list[str]:
        pairs = self.synonyms.get(key, set())
        pool = [v for v in self.values[key] if v != own and frozenset((own, v)) not in pairs]
        n = min(self.negatives, len(pool))
        if self.alike_share <= 0:
            return self.rng.sample(pool, n)
        near = [v for v in self.alike.get(key, {}).get(own, []) if v in pool]
        picked = self.rng.sample(near, min(round(n * self.alike_share), len(near)))
        rest = [v for v in pool if v not in picked]
        return picked + self.rng.sample(rest, n - len(picked))

    def _number_edit(self, b: Tagset) -> list[str]:
        from ..data.value_draws import neighbor_number

        numbers = [(k, v) for k, v in b.pairs if neighbor_number(v, self.rng) is not None]
        if not numbers:
            return []
        key, value = self.rng.choice(numbers)
        moved = neighbor_number(value, self.rng)
        return [serialize(Tagset([(k, moved if k == key else x) for k, x in b.pairs]))]

    def draw(self) -> tuple[list[str], list[str]]:
        """``(anchors, columns)``: row i's positive is ``columns[i]``; the rest are negatives."""
        from ..evaluation.value_identification import draw_count, draw_irrelevant

        key = self.rng.choice(self.keys)
        pool = self.by_key[key]
        picked = pool if len(pool) <= self.size else self.rng.sample(pool, self.size)
        anchors, positives, negatives = [], [], []
        for b in picked:
            rel = dict(b.pairs)
            extra = draw_irrelevant(self.gen, self.rng, rel, draw_count(self.rng))
            anchors.append(serialize(Tagset(list(rel.items()) + list(extra.items())), rng=self.rng))
            positives.append(serialize(b))
            negatives += [serialize(Tagset([(k, v if k == key else x) for k, x in b.pairs]))
                          for v in self._others(key, b[key])]
            if self.roads:
                negatives += self._number_edit(b)
        return anchors, positives + negatives


def context_value_loss(a: Tensor, columns: Tensor, texts: list[str], scale: float) -> Tensor:
    """InfoNCE of ``a[i]`` over ``columns`` (target ``i``), columns equal in text to ``texts[i]`` masked."""
    n = a.size(0)
    logits = F.normalize(a, dim=-1) @ F.normalize(columns, dim=-1).T * scale
    same = torch.tensor([[texts[j] == texts[i] and j != i for j in range(len(texts))] for i in range(n)],
                        device=a.device)
    logits = logits.masked_fill(same, float("-inf"))
    return F.cross_entropy(logits, torch.arange(n, device=a.device))


def context_value_batches(cfg: RunConfig, run_root: str | Path) -> ContextValueBatches | None:
    """The term's batches of a run, or None when ``train.context_values`` is 0."""
    if cfg.train.context_values <= 0:
        return None
    from ..synth.run_relevance import run_matcher

    matcher = run_matcher(run_root)
    return ContextValueBatches(cfg, matcher, cfg.train.context_values, cfg.train.context_negatives,
                               bases=training_bases(run_root, matcher), seed=cfg.train.seed,
                               roads=cfg.train.context_roads, alike=cfg.train.context_alike)
