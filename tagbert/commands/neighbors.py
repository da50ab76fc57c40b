"""``tagbert neighbors``: the nearest corpus tagsets to a tagset
(:func:`tagbert.inference.index.find_neighbors`)."""
from __future__ import annotations

from .common import add_backend_arg, at_least


def register(subparsers) -> None:
    p = subparsers.add_parser("neighbors", help="the nearest real tagsets to a tagset, with cosine")
    p.add_argument("tagset", help='a tagset, e.g. "highway=primary;lanes=2"')
    p.add_argument("--k", type=int, default=10)
    p.add_argument("--model", default=None, help="tagbert-base, a model folder or a baseline (default: $TAGBERT_MODEL or tagbert-base)")
    p.add_argument("--corpus", default=None,
                   help="tagsets Parquet, OSM file or index folder (default: the bundled extracts); embedded "
                        "once per model and kept in an index in the cache ($TAGBERT_CACHE, ~/.cache/tagbert)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar while a corpus is embedded")
    add_backend_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.rules import check_utf8_path
    from ..inference.index import find_neighbors

    at_least(args.k, 1, "--k")
    if args.corpus is not None:
        check_utf8_path(args.corpus, "corpus")
    for cos, text in find_neighbors(args.tagset, args.model, k=args.k, corpus=args.corpus,
                                    progress=not args.quiet, backend=args.backend):
        print(f"{cos:+.4f}\t{text}")
    return 0
