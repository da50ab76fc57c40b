"""``tagbert prepare``: the data pipeline end to end (:func:`tagbert.data.prepare.prepare`)."""
from __future__ import annotations

from .common import add_config_args, config


def register(subparsers) -> None:
    p = subparsers.add_parser("prepare", help="the data pipeline end to end: extract, tokenizer, pairs")
    p.add_argument("-q", "--quiet", action="store_true")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run's tokenizer/ and pairs/ folders even if they are not tagbert's")
    add_config_args(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.rules import check_output_folder
    from ..data.prepare import prepare

    cfg = config(args)
    check_output_folder(cfg.data.out_dir)  # the run folder keeps other files; its parts follow the rule
    summary = prepare(cfg, progress=not args.quiet, overwrite=args.overwrite)
    print(summary.to_text())
    return 0
