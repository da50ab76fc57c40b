"""The worst-kept edits of one model: per edit type, the mean cosine by tagset size and the
bases that moved most, on the held-out bases that ``tagbert eval`` uses (same seed and cap).

    python eval/worst_edits.py --run runs/base --model tagbert-base brand_added name_changed
"""
from __future__ import annotations

import argparse
import random

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kinds", nargs="+", help="edit types (tagbert/evaluation/edits.py), e.g. brand_added")
    ap.add_argument("--run", default="runs/base")
    ap.add_argument("--model", default="tagbert-base")
    ap.add_argument("--max-bases", type=int, default=800)
    ap.add_argument("--show", type=int, default=6, help="worst bases shown per edit type")
    args = ap.parse_args()

    from tagbert.evaluation.run_data import load_run, real_part
    from tagbert.synth.run_relevance import run_matcher
    from tagbert.evaluation.metrics import paired_cosine
    from tagbert.evaluation.sensitivity import build_edits
    from tagbert.inference.model import load_model, quiet_transformers

    quiet_transformers()
    matcher = run_matcher(args.run)
    data = real_part(load_run(args.run, matcher), matcher)
    rng = random.Random(0)   # the held-out bases exactly as run_eval draws them (after its "all" bases)
    with_relevant = [t for t in data.tagsets if len(matcher.relevant_subset(t))]
    if len(with_relevant) > args.max_bases:
        rng.sample(with_relevant, args.max_bases)
    bases = data.heldout if len(data.heldout) <= args.max_bases else rng.sample(data.heldout, args.max_bases)
    edits = build_edits(bases, 0, matcher)
    model = load_model(args.model)
    kinds = np.array(edits.kind)
    for kind in args.kinds:
        idx = np.where(kinds == kind)[0]
        base, edited = [edits.base[i] for i in idx], [edits.edited[i] for i in idx]
        if not base:
            print(f"== {kind}: no edits")
            continue
        cos = paired_cosine(model.encode(base, batch_size=256), model.encode(edited, batch_size=256))
        print(f"== {kind}: n={len(idx)} mean {cos.mean():.4f} median {np.median(cos):.4f}")
        size = np.array([len(b.split(";")) for b in base])
        for lo, hi in ((1, 3), (4, 6), (7, 10), (11, 999)):
            m = (size >= lo) & (size <= hi)
            if m.any():
                print(f"   {lo}-{hi if hi < 999 else ''} tags: n={m.sum()} mean {cos[m].mean():.3f}")
        for j in np.argsort(cos)[:args.show]:
            print(f"   {cos[j]:.3f}  {base[j][:140]}\n          -> {edited[j][:140]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
