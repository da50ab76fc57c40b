"""``tagbert embed``: print or write the embeddings of tagsets (:class:`tagbert.inference.embedding.Embedder`,
reading and writing through :mod:`tagbert.inference.embed_io`)."""
from __future__ import annotations

import sys

from .common import add_backend_arg, at_least


def register(subparsers) -> None:
    p = subparsers.add_parser("embed", help="print or write the embeddings of tagsets")
    p.add_argument("tagsets", nargs="*", metavar="TAGSET", help='tagset strings, e.g. "lanes=2;oneway=yes"')
    p.add_argument("-i", "--input", help="file with one tagset per line (key=value;... or a JSON object), "
                   "- for stdin, or a tagsets .parquet from 'tagbert extract' (every unique tagset)")
    p.add_argument("-o", "--output", help="write here instead of stdout")
    p.add_argument("--format", default=None, choices=["json", "jsonl", "npy", "parquet"],
                   help="json: one array per line (default); jsonl: with the tagset; npy: float32 array "
                        "file; parquet: an embedding store (default when --output ends in .parquet)")
    p.add_argument("--model", default=None, help="tagbert-base, a model folder or a run folder (default: $TAGBERT_MODEL or tagbert-base)")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_backend_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import warnings

    from ..files.rules import check_output_file
    from ..errors import InputError
    from ..inference.embed_io import output_format, read_inputs, write_embeddings
    from ..inference.embedding import Embedder

    at_least(args.batch_size, 1, "--batch-size")
    if args.output:
        check_output_file(args.output, inputs=[args.input] if args.input not in (None, "-") else [])
    tagsets = read_inputs(args.tagsets, args.input)
    fmt = output_format(args.format, args.output)  # before the model loads
    if not tagsets:
        raise InputError("no tagsets to embed (the input was empty)")
    embedder = Embedder(args.model, backend=args.backend)
    texts = embedder.texts(tagsets)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        vectors = embedder.embed_texts(texts, batch_size=args.batch_size,
                                       progress=len(texts) > 1000 and not args.quiet)
    for w in caught:
        print(f"tagbert embed: warning: {w.message}", file=sys.stderr)
    write_embeddings(vectors, texts, fmt, args.output)
    return 0
