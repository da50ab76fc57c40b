"""Value identification: is a tagset nearer its own class value than any other value of the key,
whatever irrelevant tags it carries? A rank, so no shift shared by all embeddings changes it
(issue 37); counting exact tags scores 1 by construction.

For every class key (``tagbert/resources/class_keys.txt``) the values are the key's commonest in
the iD presets that ship with tagbert (:func:`~tagbert.evaluation.class_separation.class_values`,
at most :data:`MAX_VALUES`). Two settings, built from what the run folder holds:

* **bare**: the relevant tags are the class tag alone, with the tag its values need
  (:data:`CONTEXT`: a cuisine is a restaurant's, a surface a road's); values drawn uniformly over
  the key's values, so rare ones count as much as common ones;
* **in context**: the relevant tags of the run's held-out tagsets (validation groups) and of
  tagsets drawn from its held-out presets that hold the key with one of its values.

The query is the relevant tags plus ``n`` irrelevant tags (``n`` in 1-10, drawn as
:data:`~tagbert.evaluation.poi_retrieval.IRRELEVANT_COUNTS`) from the irrelevant-tag generator,
the run's withheld families included; tag order shuffled. The candidates are the same relevant
tags with the key set to each value. Per key: hit@1 (the own value strictly first) and the median
margin cos(query, own) - max cos(query, wrong). Pairs of :data:`SYNONYM_FILE` are never wrong for
each other.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..relevance import KeyMatcher, class_keys
from ..tags import Tagset, serialize
from .evaluators import Row, RunSetEvaluator
from .metrics import unit
from .poi_retrieval import IRRELEVANT_COUNTS

MAX_VALUES = 30
BARE_QUERIES = 60        # per key
CONTEXT_QUERIES = 40     # per key
CONTEXT = {"cuisine": (("amenity", "restaurant"),), "surface": (("highway", "residential"),),
           "sport": (("leisure", "pitch"),), "vending": (("amenity", "vending_machine"),)}
SYNONYM_FILE = "value_synonyms.txt"


def value_synonyms() -> dict[str, set[frozenset[str]]]:
    """``{key: {frozenset({a, b}), ...}}`` from :data:`SYNONYM_FILE`."""
    text = resources.files("tagbert.resources").joinpath(SYNONYM_FILE).read_text(encoding="utf-8")
    out: dict[str, set[frozenset[str]]] = {}
    for line in text.splitlines():
        parts = line.split("#", 1)[0].split()
        if parts:
            key, a, b = parts
            out.setdefault(key, set()).add(frozenset((a, b)))
    return out


def key_values(keys=None, max_values: int = MAX_VALUES, presets=None) -> dict[str, list[str]]:
    """Each class key's values (keys with fewer than two are left out)."""
    from .class_separation import class_values

    keys = class_keys() if keys is None else keys
    return class_values(presets, keys={k: () for k in keys}, max_values=max_values)


def exempt_mask(key: str, own: str, values: list[str], synonyms: dict) -> np.ndarray:
    """True where a value is ``own`` or a listed near-synonym of it (never a wrong candidate)."""
    pairs = synonyms.get(key, set())
    return np.array([v == own or frozenset((own, v)) in pairs for v in values])


def draw_irrelevant(gen, rng: random.Random, base: dict, n: int) -> dict[str, str]:
    """``n`` (or as many as a few draws give) generated irrelevant tags for ``base``."""
    tags: dict[str, str] = {}
    for _ in range(6):
        if len(tags) >= n:
            break
        for k, v in gen.sample(rng, base):
            if len(tags) < n and k not in tags and k not in base:
                tags[k] = v
    return tags


def draw_count(rng: random.Random) -> int:
    return rng.choices(list(IRRELEVANT_COUNTS), weights=list(IRRELEVANT_COUNTS.values()))[0]


@dataclass
class ValueQuery:
    key: str
    value: str
    query: str
    relevant: tuple[tuple[str, str], ...]   # the query's relevant tags (the key at its own value)


@dataclass
class ValueIdentificationSet:
    values: dict[str, list[str]] = field(default_factory=dict)
    queries: dict[str, list[ValueQuery]] = field(default_factory=dict)   # setting -> queries


def _context_bases(run_dir, data, matcher: KeyMatcher, seed: int, rng: random.Random) -> list[Tagset]:
    bases = [matcher.relevant_subset(ts) for ts in (data.heldout if data is not None else [])]
    from ..config import load_config
    from ..runs import RunFolder

    run = RunFolder.at(run_dir)
    cfg = load_config(run.prepare_config) if run.prepare_config.is_file() else None
    if cfg is not None and cfg.data.heldout_presets > 0:
        from ..synth.preset_sampler import PresetSampler
        from ..synth.presets import heldout_presets, load_presets

        presets = load_presets()
        held = heldout_presets(presets, cfg.data.heldout_presets, cfg.data.seed)
        sampler = PresetSampler([p for p in presets if p.id in held], seed=seed, matcher=matcher)
        bases += [matcher.relevant_subset(sampler.sample(rng)[1]) for _ in range(4000)]
    return list(dict.fromkeys(b for b in bases if len(b)))


def build_value_identification(run_dir: str | Path, data, matcher: KeyMatcher, *, seed: int = 0,
                               values: dict[str, list[str]] | None = None, bare_queries: int = BARE_QUERIES,
                               context_queries: int = CONTEXT_QUERIES) -> ValueIdentificationSet:
    """The queries described in the module docstring (``data``: the run's
    :class:`~tagbert.evaluation.run_data.RunData`, or None for bare queries and held-out presets only)."""
    from ..synth.irrelevant import IrrelevantTagGenerator

    values = values if values is not None else key_values()
    out = ValueIdentificationSet(values={k: vs for k, vs in values.items() if not matcher.is_irrelevant(k)})
    gen = IrrelevantTagGenerator(matcher)   # every family: the run's withheld ones too
    rng = random.Random(f"{seed}:value_identification")
    bare, context = [], []
    for key, vals in out.values.items():
        ctx = CONTEXT.get(key, ())
        for _ in range(bare_queries):
            v = rng.choice(vals)
            bare.append((key, v, tuple(ctx) + ((key, v),)))
    by_key: dict[str, list[Tagset]] = {}
    for b in _context_bases(run_dir, data, matcher, seed, rng):
        for key in out.values:
            if b.get(key) in out.values[key]:
                by_key.setdefault(key, []).append(b)
    for key in out.values:
        pool = by_key.get(key, [])
        for b in (pool if len(pool) <= context_queries else rng.sample(pool, context_queries)):
            context.append((key, b[key], b.pairs))
    for setting, items in (("bare", bare), ("context", context)):
        qs = out.queries.setdefault(setting, [])
        for key, v, rel in items:
            base = dict(rel)
            tags = {**base, **draw_irrelevant(gen, rng, base, draw_count(rng))}
            qs.append(ValueQuery(key, v, serialize(Tagset(list(tags.items())), rng=rng), tuple(rel)))
    return out


def candidates(q: ValueQuery, values: list[str]) -> list[str]:
    """The query's relevant tags with its key set to each value, in ``values``' order."""
    return [serialize(Tagset([(k, v if k == q.key else x) for k, x in q.relevant])) for v in values]


def value_identification_scores(embed, vs: ValueIdentificationSet, synonyms: dict | None = None) -> dict:
    """``{setting: {key: {n, hit@1, median_margin}, "mean_hit@1": ..., "min_hit@1": ...}}``."""
    synonyms = value_synonyms() if synonyms is None else synonyms
    out: dict = {}
    for setting, qs in vs.queries.items():
        if not qs:
            continue
        cands = [candidates(q, vs.values[q.key]) for q in qs]
        texts = list(dict.fromkeys([q.query for q in qs] + [t for c in cands for t in c]))
        row = {t: i for i, t in enumerate(texts)}
        e = unit(np.asarray(embed(texts), dtype=np.float32))
        margins: dict[str, list[float]] = {}
        for q, c in zip(qs, cands):
            cos = e[[row[t] for t in c]] @ e[row[q.query]]
            vals = vs.values[q.key]
            own = cos[vals.index(q.value)]
            wrong = cos[~exempt_mask(q.key, q.value, vals, synonyms)]
            margins.setdefault(q.key, []).append(float(own - wrong.max()))
        res = {k: {"n": len(m), "hit@1": float(np.mean(np.array(m) > 0)), "median_margin": float(np.median(m))}
               for k, m in margins.items()}
        hits = [r["hit@1"] for r in res.values()]
        out[setting] = {**res, "mean_hit@1": float(np.mean(hits)), "min_hit@1": float(np.min(hits))}
    return out


class ValueIdentification(RunSetEvaluator):
    """The run's held-out tagsets and presets, the shipped presets' class values, the generator."""

    name = "value_identification"
    SETTINGS = {"bare": "the class tag alone (with its context tag)",
                "context": "relevant tags of held-out tagsets and held-out presets"}

    build, score = staticmethod(build_value_identification), staticmethod(value_identification_scores)

    def rows(self, results: dict) -> list[Row]:
        out: list[Row] = []
        for setting, what in self.SETTINGS.items():
            r = (results.get("value_identification") or {}).get(setting)
            if not r:
                continue
            note = (f"query = {what} + 1-10 generated irrelevant tags (withheld families too); candidates = the "
                    "same relevant tags with the key at each of its commonest values; hit@1 = own value strictly "
                    "first; margin = cos(own) - max cos(wrong); near-synonyms exempt "
                    "(tagbert/evaluation/value_identification.py).")
            out.append((f"value identification ({setting}): hit@1", "mean over keys", r["mean_hit@1"], note))
            out.append((f"value identification ({setting}): hit@1", "worst key", r["min_hit@1"], note))
            for key, v in r.items():
                if isinstance(v, dict):
                    out.append((f"value identification ({setting}): hit@1", f"{key} (n={v['n']})", v["hit@1"], note))
                    out.append((f"value identification ({setting}): median margin", key, v["median_margin"], note))
        return out
