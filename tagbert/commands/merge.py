"""``tagbert merge``: per-region tagsets Parquet files -> one (:func:`tagbert.data.extract.merge`)."""
from __future__ import annotations

import json

from .common import check_threads


def register(subparsers) -> None:
    p = subparsers.add_parser("merge", help="sum per-region tagsets Parquet files into one, out of core (DuckDB)")
    p.add_argument("parts", nargs="+", metavar="PART", help="tagsets Parquet files from 'tagbert extract'")
    p.add_argument("-o", "--output", required=True, help="output Parquet file")
    p.add_argument("--memory-limit", default=None, help="DuckDB memory limit, e.g. 2GB (the default); beyond it DuckDB spills")
    p.add_argument("--threads", type=int, default=None, help="DuckDB threads (default: every core)")
    p.add_argument("--temp-dir", default=None, help="where DuckDB spills (default: a temporary folder)")
    p.add_argument("-q", "--quiet", action="store_true", help="one-line summary")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.rules import check_output_file
    from ..data.extract import merge

    check_output_file(args.output, inputs=args.parts)
    check_threads(args)
    stats = merge(args.parts, args.output, threads=args.threads, memory_limit=args.memory_limit,
                  temp_directory=args.temp_dir)
    print(json.dumps(stats, indent=None if args.quiet else 2))
    return 0
