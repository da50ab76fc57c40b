"""``tagbert eval``: models and baselines on the evaluation suites
(:func:`tagbert.evaluation.runner.run_eval`)."""
from __future__ import annotations

from pathlib import Path

from .common import add_backend_arg, at_least


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="evaluate models and baselines: probes, retrieval, neighbors, linear probes")
    p.add_argument("models", nargs="+", metavar="MODEL",
                   help="model folders or baselines: minilm, bag-of-tags, bag-of-relevant-tags, random-tagbert; "
                        "a folder is fed the text format it reads, or the one a suffix names "
                        "(tagbert-base@sdtagnet: SDTagNet's 'key: value, ' text)")
    p.add_argument("-o", "--output", required=True, help="output folder (metrics.json, report.md, PNGs)")
    p.add_argument("--run", default="runs/quickstart", help="run folder with tagsets.parquet and pairs/")
    p.add_argument("--suites", default=None,
                   help="comma-separated subset of sensitivity,retrieval,neighbors,linear_probes,"
                        "generalisation,class_separation,poi_retrieval,value_identification,rank_invariance,figures")
    p.add_argument("--max-bases", type=int, default=3000, help="run tagsets sampled as bases for the edit probes")
    p.add_argument("--k", type=int, default=10, help="neighbors / retrieval cut-off")
    p.add_argument("--panel", default=None, help="heat-map panel file (default tagbert/resources/panels/heatmap.txt)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    add_backend_arg(p, "onnx (default): model folders with [CLS] pooling on ONNX Runtime; other folders and the "
                       "minilm and random-tagbert baselines on torch; torch: every folder on sentence-transformers "
                       "(the same figures to 1e-4)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the output folder even if it is not a previous output of this command")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.rules import check_input_file, check_input_folder, check_output_folder
    from ..evaluation.runner import SUITES, run_eval

    at_least(args.k, 1, "--k")
    at_least(args.max_bases, 1, "--max-bases")
    suites = tuple(args.suites.split(",")) if args.suites else SUITES
    if Path(args.run).exists():  # a missing run folder: run_eval says how to make one
        check_input_folder(args.run, "a run folder")
    if args.panel is not None and "figures" in suites:
        check_input_file(args.panel, "a panel file")
    check_output_folder(args.output, "eval", overwrite=args.overwrite)
    metrics = run_eval(args.models, args.output, args.run, suites=suites, max_bases=args.max_bases,
                       seed=args.seed, k=args.k, panel=args.panel, progress=not args.quiet, backend=args.backend,
                       overwrite=args.overwrite)
    print(metrics["report"])
    return 0
