"""The bare-value side term (issue 37, ``train.bare_values``): every training step, a few dozen
short class tagsets of one class key, its values drawn uniformly (so a rare value is contrasted as
often as a common one), each against the others as negatives.

A row's anchor is the class tag with the tag its values need (``amenity=restaurant;cuisine=thai``,
:data:`~tagbert.evaluation.value_identification.CONTEXT`); its positive adds 1-5 irrelevant tags
from the run's irrelevant-tag generator (its withheld families excluded, as in the run's pairs).
The values are those of the presets the run trained on (its held-out presets left out, so the
held-out suites stay unseen). The term is the symmetric InfoNCE over the rows at ``train.scale``;
its rows hold distinct values, so nothing needs masking.
"""
from __future__ import annotations

import random
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import Tensor

from ..config import RunConfig
from ..relevance import KeyMatcher, class_keys
from ..tags import Tagset, serialize

MAX_IRRELEVANT = 5


def trained_class_values(cfg: RunConfig, matcher: KeyMatcher, presets=None) -> dict[str, list[str]]:
    """Every class key's values in the presets the run's corpus drew from (held-out ones left out)."""
    from ..evaluation.class_separation import class_values
    from ..synth.presets import heldout_presets, load_presets

    presets = presets if presets is not None else load_presets()
    if cfg.data.heldout_presets > 0:
        held = heldout_presets(presets, cfg.data.heldout_presets, cfg.data.seed)
        presets = [p for p in presets if p.id not in held]
    keys = {k: () for k in class_keys() if not matcher.is_irrelevant(k)}
    return class_values(presets, keys=keys, max_values=10 ** 6)


class BareValueBatches:
    """Draws the side term's (anchor, positive) texts, one step at a time (``seed``: a stream of its own)."""

    def __init__(self, cfg: RunConfig, matcher: KeyMatcher, size: int, *, seed: int = 0, values=None):
        from ..evaluation.value_identification import CONTEXT
        from ..synth.irrelevant import IrrelevantTagGenerator

        self.values = values if values is not None else trained_class_values(cfg, matcher)
        self.keys = sorted(k for k, vs in self.values.items() if len(vs) >= 2)
        self.context, self.size = CONTEXT, int(size)
        self.gen = IrrelevantTagGenerator(matcher, exclude_families=cfg.data.heldout_families,
                                          value_word_names=cfg.data.value_word_names)
        self.rng = random.Random(f"{seed}:bare_values")

    def draw(self) -> tuple[list[str], list[str]]:
        from ..evaluation.value_identification import draw_irrelevant

        key = self.rng.choice(self.keys)
        vals = self.values[key]
        picked = vals if len(vals) <= self.size else self.rng.sample(vals, self.size)
        anchors, positives = [], []
        for v in picked:
            base = dict(self.context.get(key, ())) | {key: v}
            extra = draw_irrelevant(self.gen, self.rng, base, self.rng.randint(1, MAX_IRRELEVANT))
            anchors.append(serialize(Tagset(list(base.items()))))
            positives.append(serialize(Tagset(list(base.items()) + list(extra.items())), rng=self.rng))
        return anchors, positives


def symmetric_infonce(a: Tensor, p: Tensor, scale: float) -> Tensor:
    """Mean of a -> p and p -> a cross-entropy over the rows' cosine logits (row i's target is i)."""
    logits = F.normalize(a, dim=-1) @ F.normalize(p, dim=-1).T * scale
    target = torch.arange(a.size(0), device=a.device)
    return (F.cross_entropy(logits, target) + F.cross_entropy(logits.T, target)) / 2


def bare_value_batches(cfg: RunConfig, run_root: str | Path) -> BareValueBatches | None:
    """The side term's batches of a run, or None when ``train.bare_values`` is 0."""
    if cfg.train.bare_values <= 0:
        return None
    from ..synth.run_relevance import run_matcher

    return BareValueBatches(cfg, run_matcher(run_root), cfg.train.bare_values, seed=cfg.train.seed)
