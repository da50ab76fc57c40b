"""``tagbert pairs``: relevant-tag positive pairs (:func:`tagbert.data.pairs.build_pairs`)."""
from __future__ import annotations

import json

from .common import add_config_args, config


def register(subparsers) -> None:
    p = subparsers.add_parser("pairs", help="relevant-tag positive pairs -> train/validation Parquet")
    p.add_argument("tagsets", help="tagsets Parquet from 'tagbert extract'")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--pairs-per-group", type=int, default=None)
    p.add_argument("--val-fraction", type=float, default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--hard-negatives", action="store_true", help="add one-edit hard negatives")
    p.add_argument("--memory-limit", default=None, help="DuckDB memory limit of the grouping, e.g. 1GB (the default)")
    p.add_argument("--temp-dir", default=None, help="where DuckDB spills and the intermediate files go "
                                                     "(default: a temporary folder)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the output folder even if it is not a previous output of this command")
    add_config_args(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.rules import check_output_folder
    from ..data.corpus import pairs_generator
    from ..data.pairs import build_pairs
    from ..synth.run_relevance import run_matcher

    cfg = config(args, {"pairs.pairs_per_group": args.pairs_per_group, "pairs.val_fraction": args.val_fraction,
                        "pairs.seed": args.seed, "pairs.hard_negatives": True if args.hard_negatives else None})
    check_output_folder(args.output, "pairs", overwrite=args.overwrite)
    matcher = run_matcher(cfg)
    report = build_pairs(args.tagsets, args.output, cfg.pairs, matcher, generator=pairs_generator(cfg, matcher),
                         memory_limit=args.memory_limit, temp_directory=args.temp_dir, overwrite=args.overwrite)
    print(json.dumps(report, indent=2))
    return 0
