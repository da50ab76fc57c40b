"""``tagbert extract``: OSM files -> a tagsets Parquet (:func:`tagbert.data.extract.extract`)."""
from __future__ import annotations

import json

from .common import check_threads


def register(subparsers) -> None:
    p = subparsers.add_parser("extract", help="OSM file(s) -> unique tagsets Parquet")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help=".osm.pbf, .osm or .osm.bz2 files; the word 'bundled' means the bundled extracts")
    p.add_argument("-o", "--output", required=True, help="output Parquet file")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, one-line summary")
    p.add_argument("--reader", choices=("auto", "duckdb", "pyosmium"), default="auto",
                   help="auto (default): DuckDB for .osm.pbf inputs, pyosmium for other formats or if DuckDB fails")
    p.add_argument("--threads", type=int, default=None, help="DuckDB reader threads (default: every core)")
    p.add_argument("--memory-limit", default=None,
                   help="DuckDB reader memory limit, e.g. 2GB (the default); beyond it the grouping spills to disk")
    p.add_argument("--temp-dir", default=None, help="where the DuckDB reader spills (default: a temporary folder)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.bundled import expand_inputs
    from ..files.rules import check_output_file
    from ..data.extract import extract

    check_output_file(args.output, inputs=expand_inputs(args.inputs))
    check_threads(args)
    stats = extract(args.inputs, args.output, progress=not args.quiet, reader=args.reader, threads=args.threads,
                    memory_limit=args.memory_limit, temp_directory=args.temp_dir)
    print(json.dumps(stats, indent=None if args.quiet else 2))
    return 0
