"""The generalisation suite: the sensitivity edits on data training never saw, per source, next to
the same figures in domain.

Evaluation sets (each a list of base tagsets, built once, before any model runs):

* ``in-domain <source>``: members of the run's held-out (validation) groups, one set per corpus
  source (``real:helsinki.osm.pbf``, ``synthetic:presets``): unseen groups, seen kinds of data;
* ``held-out presets``: tagsets drawn only from the presets the run's corpus withheld
  (``data.heldout_presets``), so their tag combinations and often their keys never occurred;
* ``held-out extract <file>``: tagsets of a real OSM extract that is not among the run's inputs
  (default: the bundled extracts the run did not use), minus those whose relevant group the run
  trained on;

and the irrelevant-key families the run's generator withheld (``data.heldout_families``): for
in-domain bases, cos(base, base + one held-out family's tags) against the same for a family the
generator used. Every set reports the all-meaningful triplet accuracy and mean cosine, the mean
cosine of irrelevant edits and the per-edit-type figures, so that "within 0.05 of in-domain" can
be read off one table.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..relevance import KeyMatcher
from ..tags import Tagset, serialize
from .metrics import paired_cosine
from .sensitivity import EditSet, build_edits, sensitivity_scores


@dataclass
class GeneralisationData:
    bases: dict[str, list[Tagset]] = field(default_factory=dict)      # eval set -> bases
    family_edits: dict[str, tuple[list[str], list[str]]] = field(default_factory=dict)  # label -> (base, edited)
    heldout_families: list[str] = field(default_factory=list)


def _sample(items: list, n: int, rng: random.Random) -> list:
    return items if len(items) <= n else rng.sample(items, n)


def build_generalisation(run_dir: str | Path, data, matcher: KeyMatcher, *, max_bases: int = 1500,
                         seed: int = 0, extracts: list[str] | None = None) -> GeneralisationData:
    """The evaluation sets of a run (``data`` is the run's :class:`~tagbert.evaluation.run_data.RunData`)."""
    from ..config import load_config
    from ..runs import RunFolder

    run = RunFolder.at(run_dir)
    cfg = load_config(run.prepare_config) if run.prepare_config.is_file() else None
    rng = random.Random(f"{seed}:generalisation")  # one stream, drawn in the order below
    out = GeneralisationData()
    by_source: dict[str, list[Tagset]] = {}
    for ts, src in zip(data.heldout, data.heldout_sources):
        by_source.setdefault(src, []).append(ts)
    for src in sorted(by_source):
        out.bases[f"in-domain {src}"] = _sample(by_source[src], max_bases, rng)
    if cfg is not None and cfg.data.heldout_presets > 0:
        out.bases["held-out presets"] = _heldout_preset_bases(cfg, matcher, max_bases, seed)
    for name, fresh in _unseen_extract_bases(cfg, data, matcher, extracts):
        out.bases[f"held-out extract {name}"] = _sample(fresh, max_bases, rng)
    if cfg is not None and cfg.data.heldout_families:
        bases = _sample([ts for src in sorted(by_source) for ts in by_source[src]], max_bases, rng)
        out.heldout_families = list(cfg.data.heldout_families)
        out.family_edits = _family_edits(bases, out.heldout_families, matcher, seed)
    return out


def _heldout_preset_bases(cfg, matcher: KeyMatcher, max_bases: int, seed: int) -> list[Tagset]:
    """Up to ``max_bases`` unique tagsets drawn from the presets the run held out."""
    from ..synth.preset_sampler import PresetSampler
    from ..synth.presets import heldout_presets, load_presets

    presets = load_presets()
    held = heldout_presets(presets, cfg.data.heldout_presets, cfg.data.seed)
    sampler = PresetSampler([p for p in presets if p.id in held], seed=seed, matcher=matcher)
    draw_rng = random.Random(f"{seed}:heldout-presets")
    seen: dict[Tagset, None] = {}
    for _ in range(max_bases * 3):
        _, ts = sampler.sample(draw_rng)
        if len(matcher.relevant_subset(ts)):
            seen.setdefault(ts)
        if len(seen) >= max_bases:
            break
    return list(seen)


def _unseen_extract_bases(cfg, data, matcher: KeyMatcher, extracts: list[str] | None):
    """(file name, tagsets whose relevant subset training never saw) of each extract the run did
    not train on: ``extracts`` when given, else the bundled ones its config does not name."""
    from ..files.bundled import bundled_osm_files, expand_inputs

    # a run without its prepare config (hand-made) names no inputs: no extract is known to be unseen
    if extracts:
        candidates = [Path(p) for p in expand_inputs(extracts)]
    elif cfg is not None:
        used = {p.resolve() for p in expand_inputs(list(cfg.data.inputs))}
        candidates = [p for p in bundled_osm_files() if p.resolve() not in used]
    else:
        candidates = []
    if not candidates:
        return
    from ..data.extract import extract_tagsets
    from ..data.tagsets import iter_tagsets

    trained = {matcher.relevant_subset(ts).canonical for ts in data.tagsets}
    for path in candidates:
        fresh = [ts for ts, _ in iter_tagsets(extract_tagsets([path]))
                 if len(matcher.relevant_subset(ts)) and matcher.relevant_subset(ts).canonical not in trained]
        if fresh:
            yield path.name, fresh


def _family_edits(bases: list[Tagset], held: list[str], matcher: KeyMatcher,
                  seed: int) -> dict[str, tuple[list[str], list[str]]]:
    """(base texts, edited texts) per label: each base with one bundle of a held-out family, and
    of a seen family, added (tags it already has are kept)."""
    from ..synth.irrelevant import FAMILIES, IrrelevantTagGenerator

    gen = IrrelevantTagGenerator(matcher)
    seen_fams = [f for f in FAMILIES if f not in held]
    out = {}
    for label, fams in (("held-out families", held), ("seen families", seen_fams)):
        base_texts, edited = [], []
        for ts in bases:
            text = serialize(ts)
            r = random.Random(f"{seed}:{label}:{text}")
            tags = dict(ts.pairs)
            for k, v in gen.family_tags(r.choice(fams), r, ts):
                tags.setdefault(k, v)
            new = Tagset(list(tags.items()))
            if new != ts:
                base_texts.append(text)
                edited.append(serialize(new))
        out[label] = (base_texts, edited)
    return out


def generalisation_edits(gd: GeneralisationData, seed: int = 0,
                         matcher: KeyMatcher | None = None) -> dict[str, EditSet]:
    """The sensitivity edits of every evaluation set (the same for every model: build them once)."""
    return {name: build_edits(bases, seed, matcher) for name, bases in gd.bases.items()}


def generalisation_scores(embed, gd: GeneralisationData, seed: int = 0, matcher: KeyMatcher | None = None,
                          edits: dict[str, EditSet] | None = None) -> dict:
    """One model's scores on every evaluation set (``edits``: :func:`generalisation_edits`, built
    here when not given)."""
    edits = generalisation_edits(gd, seed, matcher) if edits is None else edits
    res: dict = {}
    for name, bases in gd.bases.items():
        es = edits[name]
        res[name] = {"bases": len(bases), **(sensitivity_scores(embed, es) if es.base else {})}
    for label, (base, edited) in gd.family_edits.items():
        if base:
            cos = paired_cosine(embed(base), embed(edited))
            res[label] = {"n": len(base), "mean_cos": float(np.mean(cos))}
    return res


def generalisation_rows(r: dict) -> list[tuple[str, float]]:
    """Table rows (label, value) of one model's generalisation results."""
    rows: list[tuple[str, float]] = []
    for name, s in r.items():
        if "all_meaningful" in s:
            rows.append((f"{name} (bases={s['bases']}): all-meaningful triplet accuracy",
                         s["all_meaningful"]["triplet_accuracy"]))
            rows.append((f"{name}: all-meaningful mean cosine", s["all_meaningful"]["mean_cos"]))
            rows.append((f"{name}: all-irrelevant mean cosine", s["all_irrelevant"]["mean_cos"]))
        elif "mean_cos" in s:
            rows.append((f"irrelevant tags of {name} added (n={s['n']}): mean cosine", s["mean_cos"]))
    return rows
