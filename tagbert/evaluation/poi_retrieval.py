"""POI retrieval under brand and name noise: do the tagsets with the same relevant tags come first
among thousands of chain, brand and operator tagsets, whatever irrelevant tags they carry?

Built from what the project may read, on presets training never saw:

* **classes**: the run's held-out presets (``data.heldout_presets``, as the generalisation suite
  reads them) whose tags hold a point-of-interest key (:data:`POI_KEYS`: ``shop``, ``amenity``,
  ``cuisine``, ``office``, ``healthcare``, ``craft``, ``leisure``, ``tourism``, ``man_made``,
  ``route``). Each preset's bare tags are one class (``shop=outdoor``); the other classes are
  the relevant subsets of tagsets drawn from those presets (:class:`~tagbert.synth.preset_sampler.PresetSampler`:
  ``shop=outdoor;wheelchair=yes``). A run that withheld no presets has no classes (the suite
  reports nothing).
* **chains**: identities from the irrelevant-tag generator (tagbert/synth/irrelevant.py, the run's
  held-out families excluded), in the scripts and languages of its countries: a brand bundle
  (``brand``, ``name``, ``brand:wikidata``, ``brand:xx`` ...; 60%), an operator bundle
  (``operator``, ``operator:wikidata`` ...; 20%) or a names bundle (``name``, ``name:xx``, ...;
  20%), each with 0-3 more ``name:xx`` variants of its name. A class has 1-3 chains; a quarter of
  the chains are shared with another class of the same key, as a brand with two kinds of shop
  (``shop=outdoor`` and ``shop=bed`` under one brand: only the class value tells them apart).
* **tagsets**: 2-6 per class, each of a chain of its class: the relevant tags plus ``n``
  irrelevant tags, ``n`` drawn from :data:`IRRELEVANT_COUNTS` (1-10, median 3, a fifth at 6 or
  more, as real chains have): first some of the chain's identity tags in their order (``brand``,
  ``name``, ``brand:wikidata``: the commonest chain shape), then tags the generator draws for the
  tagset itself (contact, address, opening hours ...). Tag order is shuffled; no text repeats.

Classes are added until the pool holds at least ``min_docs`` (5,000) tagsets. Queries are
``max_queries`` tagsets drawn from the pool; a query's relevant documents are the other tagsets
with exactly its relevant tags (:class:`~tagbert.relevance.KeyMatcher`), the query itself excluded.
MRR@10 and recall@10 (share of the relevant documents in the top 10: a class has at most 5 others)
overall and per bucket of the query's number of irrelevant tags (:data:`BUCKETS`). Everything is a
function of the run's prepare config and ``seed``.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import load_config
from ..relevance import KeyMatcher
from ..runs import RunFolder
from ..synth.irrelevant import IrrelevantTagGenerator
from ..synth.preset_sampler import PresetSampler
from ..synth.presets import heldout_presets, load_presets
from ..tags import Tagset, serialize
from .metrics import retrieval_metrics, unit

POI_KEYS = ("shop", "amenity", "cuisine", "office", "healthcare", "craft", "leisure", "tourism", "man_made", "route")
# P(n irrelevant tags on a tagset), n = 1..10: median 3, P(n >= 6) = 0.19
IRRELEVANT_COUNTS = {1: 0.14, 2: 0.26, 3: 0.22, 4: 0.11, 5: 0.08, 6: 0.06, 7: 0.05, 8: 0.04, 9: 0.02, 10: 0.02}
BUCKETS = (("1", 1, 1), ("2", 2, 2), ("3", 3, 3), ("4-5", 4, 5), ("6+", 6, 10 ** 6))
CHAIN_KINDS = {"brand": 0.6, "operator": 0.2, "names": 0.2}
SHARED_CHAIN = 0.25
MIN_DOCS = 5000
MAX_QUERIES = 1000
_NAME_LANGS = ("en", "de", "fr", "es", "it", "ru", "ja", "zh", "ko", "ar", "pl", "fi", "sv", "pt", "nl")


@dataclass
class PoiRetrievalSet:
    docs: list[str] = field(default_factory=list)
    keys: list[tuple] = field(default_factory=list)           # relevant subset (canonical) per doc
    irrelevant: list[int] = field(default_factory=list)       # irrelevant tags per doc
    queries: list[int] = field(default_factory=list)          # indices into docs
    presets: list[str] = field(default_factory=list)          # the held-out POI presets used
    classes: int = 0


def heldout_poi_presets(run_dir: str | Path, presets=None) -> list:
    """The presets of ``run_dir``'s prepare config's held-out share that hold a :data:`POI_KEYS`
    key with a fixed value (none when the run withheld none or has no prepare config)."""
    run = RunFolder.at(run_dir)
    if not run.prepare_config.is_file():
        return []
    cfg = load_config(run.prepare_config)
    if cfg.data.heldout_presets <= 0:
        return []
    presets = presets if presets is not None else load_presets()
    held = heldout_presets(presets, cfg.data.heldout_presets, cfg.data.seed)
    return [p for p in presets if p.id in held and any(k in POI_KEYS and v != "*" for k, v in p.tags.items())]


def _chain(gen, rng: random.Random, base: dict) -> tuple[str, list[tuple[str, str]]]:
    """(kind, identity tags in order) of a new chain for tagsets like ``base``."""
    kind = rng.choices(list(CHAIN_KINDS), weights=list(CHAIN_KINDS.values()))[0]
    if kind not in gen.families:
        kind = "names"
    tags = list(gen.family_tags(kind, rng, base))
    name = dict(tags).get("name") or dict(tags).get(kind if kind != "names" else "name")
    if name:
        for lang in rng.sample(_NAME_LANGS, rng.randint(0, 3)):
            tags.append((f"name:{lang}", name))
    out: dict[str, str] = {}
    for k, v in tags:
        if gen.matcher.is_irrelevant(k):
            out.setdefault(k, v)
    return kind, list(out.items())


def _draw_count(rng: random.Random) -> int:
    return rng.choices(list(IRRELEVANT_COUNTS), weights=list(IRRELEVANT_COUNTS.values()))[0]


def build_poi_retrieval(run_dir: str | Path, matcher: KeyMatcher, *, seed: int = 0, min_docs: int = MIN_DOCS,
                        max_queries: int = MAX_QUERIES, presets=None) -> PoiRetrievalSet:
    """The pool and queries described in the module docstring."""
    out = PoiRetrievalSet()
    poi = heldout_poi_presets(run_dir, presets)
    if not poi:
        return out
    out.presets = [p.id for p in poi]
    held_families = list(load_config(RunFolder.at(run_dir).prepare_config).data.heldout_families)
    rng = random.Random(f"{seed}:poi_retrieval")  # one stream for the whole pool, in a fixed order
    pool = _PoolBuilder(out, IrrelevantTagGenerator(matcher, exclude_families=held_families), rng)
    sampler = PresetSampler(poi, seed=seed, matcher=matcher)
    # classes: every preset's bare tags, then drawn tagsets' relevant subsets
    for p in poi:
        pool.add_class(matcher.relevant_subset(Tagset({k: v for k, v in p.tags.items() if v != "*"})))
    for _ in range(50 * min_docs):
        if len(out.docs) >= min_docs:
            break
        _, ts = sampler.sample(rng)
        pool.add_class(matcher.relevant_subset(ts))
    counts: dict[tuple, int] = {}
    for k in out.keys:
        counts[k] = counts.get(k, 0) + 1
    candidates = [i for i, k in enumerate(out.keys) if counts[k] >= 2]
    out.queries = sorted(candidates if len(candidates) <= max_queries else rng.sample(candidates, max_queries))
    return out


class _PoolBuilder:
    """Adds a class (a relevant subset with a POI key) to the pool: 2-6 documents, each the class's
    tags plus a draw of irrelevant tags, part of them from one of 1-3 identity chains (shared
    with other classes of the same key at rate SHARED_CHAIN)."""

    def __init__(self, out: PoiRetrievalSet, gen: IrrelevantTagGenerator, rng: random.Random):
        self.out, self.gen, self.rng = out, gen, rng
        self.seen_classes: set[tuple] = set()
        self.texts: set[str] = set()
        self.chains_by_key: dict[str, list[list[tuple[str, str]]]] = {}

    def add_class(self, rel: Tagset) -> None:
        key = next((k for k in POI_KEYS if k in rel), None)
        if key is None or rel.canonical in self.seen_classes:
            return
        self.seen_classes.add(rel.canonical)
        base = dict(rel.pairs)
        chains = self._chains(key, base)
        added = 0
        for _ in range(self.rng.randint(2, 6)):
            for _try in range(5):
                if self._add_doc(rel, base, chains):
                    added += 1
                    break
        self.out.classes += added > 0

    def _chains(self, key: str, base: dict) -> list[list[tuple[str, str]]]:
        rng, chains = self.rng, []
        for _ in range(rng.randint(1, 3)):
            pool = self.chains_by_key.setdefault(key, [])
            if pool and rng.random() < SHARED_CHAIN:
                chains.append(pool[rng.randrange(len(pool))])
            else:
                chains.append(_chain(self.gen, rng, base)[1])
                pool.append(chains[-1])
        return chains

    def _add_doc(self, rel: Tagset, base: dict, chains) -> bool:
        """One document drawn for the class; False (nothing added) when its text is already in the pool."""
        rng = self.rng
        identity = chains[rng.randrange(len(chains))]
        n = _draw_count(rng)
        m = min(n, rng.randint(1, len(identity))) if identity and rng.random() < 0.85 else 0
        tags = dict(identity[:m])
        for _more in range(4):
            if len(tags) >= n:
                break
            for k, v in self.gen.sample(rng, base):
                if len(tags) < n and k not in tags and k not in base:
                    tags[k] = v
        text = serialize(Tagset(list(rel.pairs) + list(tags.items())), rng=rng)
        if text in self.texts:
            return False
        self.texts.add(text)
        self.out.docs.append(text)
        self.out.keys.append(rel.canonical)
        self.out.irrelevant.append(len(tags))
        return True


def _bucket(n: int) -> str:
    return next(name for name, lo, hi in BUCKETS if lo <= n <= hi)


def poi_retrieval_scores(embed, rs: PoiRetrievalSet, k: int = 10) -> dict:
    """MRR@k, recall@k ... overall (``all``) and per irrelevant-tag bucket of the query."""
    if not rs.queries:
        return {}
    e = unit(np.asarray(embed(rs.docs), dtype=np.float32))
    q = np.asarray(rs.queries)
    scores = e[q] @ e.T
    ids = {kk: i for i, kk in enumerate(dict.fromkeys(rs.keys))}
    keys = np.array([ids[kk] for kk in rs.keys])
    relevant = keys[q][:, None] == keys[None, :]
    exclude = np.zeros_like(relevant)
    exclude[np.arange(len(q)), q] = True
    buckets = np.array([_bucket(rs.irrelevant[i]) for i in rs.queries])
    out = {"all": retrieval_metrics(scores, relevant, exclude=exclude, k=k)}
    for name, _, _ in BUCKETS:
        sel = buckets == name
        if sel.any():
            out[name] = retrieval_metrics(scores[sel], relevant[sel], exclude=exclude[sel], k=k)
    out["corpus"] = len(rs.docs)
    out["classes"] = rs.classes
    out["presets"] = len(rs.presets)
    return out
