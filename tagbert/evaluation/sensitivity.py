"""The sensitivity suite: one meaningful or one irrelevant edit of real tagsets (the edits of
:mod:`tagbert.evaluation.edits`); mean cosine(base, edited) per edit type and, per meaningful edit,
the triplet accuracy P(cos(base, irrelevant edit) > cos(base, meaningful edit))."""
from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np

from ..relevance import KeyMatcher
from ..tags import Tagset, serialize
from .edits import IRRELEVANT_EDITS, MATCHER_EDITS, MEANINGFUL_EDITS, edit_rng
from .metrics import paired_cosine


@dataclass
class EditSet:
    base: list[str]
    edited: list[str]
    kind: list[str]          # edit name
    comparator: list[str]    # an irrelevant edit of the same base (for the triplets)


def build_edits(bases: list[Tagset], seed: int = 0, matcher: KeyMatcher | None = None) -> EditSet:
    """Apply every edit type where it applies; each base also gets one irrelevant comparator edit
    (drawn among the irrelevant edits that apply) for the triplet accuracy. An edit counts only
    if it is what its type says under ``matcher`` (a run's own relevance definition may, say,
    call ``surface`` irrelevant): a meaningful edit changes the relevant subset, an irrelevant
    edit leaves it equal."""
    matcher = matcher or KeyMatcher.default()
    out = EditSet([], [], [], [])
    for ts in bases:
        text = serialize(ts)
        relevant = matcher.relevant_subset(ts)
        irr = {}
        for name, fn in IRRELEVANT_EDITS.items():
            rng = edit_rng(seed, text, name)
            e = fn(ts, rng, matcher) if name in MATCHER_EDITS else fn(ts, rng)
            if e is not None and e != ts and matcher.relevant_subset(e) == relevant:
                irr[name] = serialize(e)
        comp_rng = random.Random(f"{seed}:comparator:{text}")
        comparator = irr[comp_rng.choice(sorted(irr))] if irr else text
        for name, fn in MEANINGFUL_EDITS.items():
            e = fn(ts, edit_rng(seed, text, name))
            if e is not None and e != ts and matcher.relevant_subset(e) != relevant:
                out.base.append(text), out.edited.append(serialize(e)), out.kind.append(name)
                out.comparator.append(comparator)
        for name, e in irr.items():
            out.base.append(text), out.edited.append(e), out.kind.append(name), out.comparator.append(comparator)
    return out


def sensitivity_scores(embed, edits: EditSet) -> dict:
    """Per edit type: n, mean cosine; per meaningful type also triplet accuracy."""
    cos = paired_cosine(embed(edits.base), embed(edits.edited))
    comp = paired_cosine(embed(edits.base), embed(edits.comparator))
    kinds = np.array(edits.kind)
    res: dict = {}
    for name in list(MEANINGFUL_EDITS) + list(IRRELEVANT_EDITS):
        m = kinds == name
        if not m.any():
            res[name] = {"n": 0}
            continue
        r = {"n": int(m.sum()), "mean_cos": float(cos[m].mean())}
        if name in MEANINGFUL_EDITS:
            r["triplet_accuracy"] = float(np.mean(comp[m] > cos[m]))
        res[name] = r
    mm = np.isin(kinds, list(MEANINGFUL_EDITS))
    res["all_meaningful"] = {"n": int(mm.sum()), "mean_cos": float(cos[mm].mean()) if mm.any() else float("nan"),
                             "triplet_accuracy": float(np.mean(comp[mm] > cos[mm])) if mm.any() else float("nan")}
    res["all_irrelevant"] = {"n": int((~mm).sum()),
                             "mean_cos": float(cos[~mm].mean()) if (~mm).any() else float("nan")}
    return res
