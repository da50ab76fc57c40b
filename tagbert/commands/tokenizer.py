"""``tagbert tokenizer``: train the WordPiece tokenizer (:func:`tagbert.data.tokenizer.train_tokenizer`)."""
from __future__ import annotations

import json

from .common import add_config_args, config


def register(subparsers) -> None:
    p = subparsers.add_parser("tokenizer", help="train the WordPiece tokenizer on a tagsets Parquet")
    p.add_argument("tagsets", help="tagsets Parquet from 'tagbert extract'")
    p.add_argument("-o", "--output", required=True, help="output folder (AutoTokenizer-loadable)")
    p.add_argument("--vocab-size", type=int, default=None, help="overrides tokenizer.vocab_size")
    p.add_argument("--whole-tags", choices=("none", "numbers", "classes", "all"), default=None,
                   help="overrides tokenizer.whole_tags: which tags are single words (numbers: lanes=2, oneway=yes)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the output folder even if it is not a previous output of this command")
    add_config_args(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.rules import check_output_folder
    from ..data.tokenizer import train_tokenizer

    cfg = config(args, {"tokenizer.vocab_size": args.vocab_size, "tokenizer.whole_tags": args.whole_tags})
    check_output_folder(args.output, "tokenizer", overwrite=args.overwrite)
    report = train_tokenizer(args.tagsets, args.output, cfg.tokenizer, overwrite=args.overwrite)
    print(json.dumps(report, indent=2))
    return 0
