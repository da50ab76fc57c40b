"""``tagbert index``: embed a corpus once into an index folder
(:func:`tagbert.inference.index.build_index`)."""
from __future__ import annotations

from .common import add_backend_arg


def register(subparsers) -> None:
    p = subparsers.add_parser("index", help="embed a corpus once into an index folder for 'tagbert neighbors --corpus'")
    p.add_argument("corpus", help="tagsets Parquet (tagbert extract), OSM file, or 'bundled'")
    p.add_argument("--model", default=None, help="tagbert-base, a model folder or a baseline (default: $TAGBERT_MODEL or tagbert-base)")
    p.add_argument("-o", "--output", required=True, help="index folder to write")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the output folder even if it is not a previous output of this command")
    p.add_argument("-q", "--quiet", action="store_true")
    add_backend_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.rules import check_output_folder, check_utf8_path
    from ..inference.index import build_index

    check_output_folder(args.output, "index", overwrite=args.overwrite)
    check_utf8_path(args.output, "index")  # written, it could not be read back (faiss, Arrow)
    index = build_index(args.corpus, args.model, args.output, progress=not args.quiet, overwrite=args.overwrite,
                        backend=args.backend)
    print(f"indexed {len(index.texts):,} tagsets ({index.embeddings.shape[1]} dims, model {index.meta['model']}) "
          f"into {index.folder}")
    return 0
