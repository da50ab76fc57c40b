"""Rank-based invariance: is a tagset with an irrelevant edit still nearer its base than any
tagset that means something else? A rank, so a component shared by all embeddings, which moves
every absolute cosine, changes nothing here (issue 37).

Bases: the run's held-out tagsets (validation groups, every source), at most ``max_bases``. For
each base, the **contrasts** are its meaningful edits (:data:`~tagbert.evaluation.edits.MEANINGFUL_EDITS`
that change its relevant tags) and its **class siblings**: the base with one class key's value
(``resources/class_keys.txt``) set to each other of the key's commonest values
(:func:`~tagbert.evaluation.value_identification.key_values`; listed near-synonyms excepted).
The **edits** are each irrelevant edit type that applies
(:data:`~tagbert.evaluation.edits.IRRELEVANT_EDITS`, the relevant tags left equal) and the
generator's tags of one of the run's withheld families (``data.heldout_families``), or of a family
it used (``seen families``, for comparison). An edit succeeds when
cos(edited, base) > max cos(edited, contrast); the margin is the difference. Bases without a
contrast are skipped. The mean cos(base, edited) stays as a diagnostic.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..relevance import KeyMatcher
from ..tags import Tagset, serialize
from .edits import IRRELEVANT_EDITS, MATCHER_EDITS, MEANINGFUL_EDITS, edit_rng
from .evaluators import Row, RunSetEvaluator
from .metrics import unit
from .value_identification import exempt_mask, key_values, value_synonyms

MAX_BASES = 800
MAX_SIBLINGS = 12   # per class key of a base: other values drawn among the key's commonest


@dataclass
class InvarianceSet:
    bases: list[str] = field(default_factory=list)
    contrasts: list[list[str]] = field(default_factory=list)     # per base
    edits: list[tuple[int, str, str]] = field(default_factory=list)   # (base index, edit type, edited text)


def contrasts_of(ts: Tagset, matcher: KeyMatcher, values: dict[str, list[str]], synonyms: dict,
                 seed: int = 0) -> list[str]:
    """The meaningful edits and class siblings of ``ts`` (texts, deduplicated)."""
    text = serialize(ts)
    rel = matcher.relevant_subset(ts)
    out: list[str] = []
    for name, fn in MEANINGFUL_EDITS.items():
        e = fn(ts, edit_rng(seed, text, name))
        if e is not None and e != ts and matcher.relevant_subset(e) != rel:
            out.append(serialize(e))
    rng = random.Random(f"{seed}:siblings:{text}")
    for key, vals in values.items():
        if rel.get(key) not in vals:
            continue
        others = [v for v, ex in zip(vals, exempt_mask(key, ts[key], vals, synonyms)) if not ex]
        for v in (others if len(others) <= MAX_SIBLINGS else rng.sample(others, MAX_SIBLINGS)):
            out.append(serialize(Tagset([(k, v if k == key else x) for k, x in ts.pairs])))
    return list(dict.fromkeys(out))


def build_rank_invariance(run_dir: str | Path, data, matcher: KeyMatcher, *, seed: int = 0,
                          max_bases: int = MAX_BASES, values: dict[str, list[str]] | None = None
                          ) -> InvarianceSet:
    """The bases, contrasts and edits described in the module docstring."""
    from ..config import load_config
    from ..runs import RunFolder
    from ..synth.irrelevant import FAMILIES, IrrelevantTagGenerator

    values = key_values() if values is None else values
    values = {k: vs for k, vs in values.items() if not matcher.is_irrelevant(k)}
    synonyms = value_synonyms()
    run = RunFolder.at(run_dir)
    cfg = load_config(run.prepare_config) if run.prepare_config.is_file() else None
    held = list(cfg.data.heldout_families) if cfg is not None else []
    families = {"held-out families": held, "seen families": [f for f in FAMILIES if f not in held]}
    gen = IrrelevantTagGenerator(matcher)
    rng = random.Random(f"{seed}:rank_invariance")
    pool = [ts for ts in dict.fromkeys(data.heldout) if len(matcher.relevant_subset(ts))]
    out = InvarianceSet()
    for ts in (pool if len(pool) <= max_bases else rng.sample(pool, max_bases)):
        contrasts = contrasts_of(ts, matcher, values, synonyms, seed)
        if not contrasts:
            continue
        text, rel = serialize(ts), matcher.relevant_subset(ts)
        edits = []
        for name, fn in IRRELEVANT_EDITS.items():
            r = edit_rng(seed, text, name)
            e = fn(ts, r, matcher) if name in MATCHER_EDITS else fn(ts, r)
            if e is not None and e != ts and matcher.relevant_subset(e) == rel:
                edits.append((name, serialize(e)))
        for label, fams in families.items():
            if fams:
                r = random.Random(f"{seed}:{label}:{text}")
                tags = dict(ts.pairs)
                for k, v in gen.family_tags(r.choice(fams), r, ts):
                    tags.setdefault(k, v)
                e = Tagset(list(tags.items()))
                if e != ts and matcher.relevant_subset(e) == rel:
                    edits.append((label, serialize(e)))
        if edits:
            out.bases.append(text)
            out.contrasts.append(contrasts)
            out.edits += [(len(out.bases) - 1, name, e) for name, e in edits]
    return out


def rank_invariance_scores(embed, inv: InvarianceSet) -> dict:
    """Per edit type (and ``all_irrelevant``): n, success rate, median margin, mean cos(base, edited)."""
    if not inv.edits:
        return {}
    texts = list(dict.fromkeys(inv.bases + [c for cs in inv.contrasts for c in cs] + [e for _, _, e in inv.edits]))
    row = {t: i for i, t in enumerate(texts)}
    e = unit(np.asarray(embed(texts), dtype=np.float32))
    kinds, margins, cosines = [], [], []
    for b, kind, edited in inv.edits:
        q = e[row[edited]]
        own = float(e[row[inv.bases[b]]] @ q)
        best = float((e[[row[c] for c in inv.contrasts[b]]] @ q).max())
        kinds.append(kind), margins.append(own - best), cosines.append(own)
    kinds_a, m, c = np.array(kinds), np.array(margins), np.array(cosines)
    out: dict = {}
    for kind in dict.fromkeys(kinds):
        sel = kinds_a == kind
        out[kind] = {"n": int(sel.sum()), "rate": float((m[sel] > 0).mean()),
                     "median_margin": float(np.median(m[sel])), "mean_cos": float(c[sel].mean())}
    irr = np.isin(kinds_a, list(IRRELEVANT_EDITS))
    if irr.any():
        out["all_irrelevant"] = {"n": int(irr.sum()), "rate": float((m[irr] > 0).mean()),
                                 "median_margin": float(np.median(m[irr])), "mean_cos": float(c[irr].mean())}
    out["bases"] = len(inv.bases)
    out["contrasts_per_base"] = float(np.mean([len(cs) for cs in inv.contrasts]))
    return out


class RankInvariance(RunSetEvaluator):
    """The run's held-out tagsets (every source), their meaningful edits and class siblings."""

    name = "rank_invariance"

    build, score = staticmethod(build_rank_invariance), staticmethod(rank_invariance_scores)

    def rows(self, results: dict) -> list[Row]:
        r = results.get("rank_invariance")
        if not r:
            return []
        note = (f"{r['bases']} held-out bases, {r['contrasts_per_base']:.1f} contrasts each (meaningful edits and "
                "class siblings); success = cos(edited, base) > every cos(edited, contrast); margin = the gap; "
                "mean cosine is a diagnostic (tagbert/evaluation/rank_invariance.py).")
        out: list[Row] = []
        for kind, v in r.items():
            if isinstance(v, dict):
                out.append(("rank invariance: rate", f"{kind} (n={v['n']})", v["rate"], note))
                out.append(("rank invariance: median margin", kind, v["median_margin"], note))
                out.append(("rank invariance: mean cos(base, edited) (diagnostic)", kind, v["mean_cos"], note))
        return out
