"""``tagbert probes``: cosine similarities on a fixed panel of small tag edits
(:func:`tagbert.evaluation.probes.quick_probes`), for one model or side by side."""
from __future__ import annotations

from .common import add_backend_arg


def register(subparsers) -> None:
    p = subparsers.add_parser("probes", help="cosine similarities on a fixed panel of small tag edits")
    p.add_argument("--model", action="append", default=None,
                   help="tagbert-base, a model folder or a run folder (default: $TAGBERT_MODEL or tagbert-base); "
                        "repeat to compare models side by side")
    add_backend_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..evaluation.probes import format_probes, format_probes_side_by_side, quick_probes
    from ..inference.embedding import Embedder

    specs = args.model or [None]
    embedders = [Embedder(m, backend=args.backend) for m in specs]  # every model loads (or fails) before any output
    results = [quick_probes(lambda texts, e=e: e.embed(texts, warn_truncation=False)) for e in embedders]
    if len(embedders) == 1:
        print(f"cosine similarity under {embedders[0].path} (meaningful edits should be low, irrelevant high):")
        print(format_probes(results[0]))
        return 0
    names = [str(m) if m is not None else "default" for m in specs]
    print("cosine similarity (meaningful edits should be low, irrelevant high):")
    print(format_probes_side_by_side(names, results))
    return 0
