"""Reproduce an evaluation table of docs/results.md: a trained model against the baselines.

    python eval/reproduce_results.py                       # runs/quickstart/model vs the four baselines
    python eval/reproduce_results.py --models runs/x/model minilm --run runs/x -o runs/x/eval

Runs ``tagbert eval MODEL... -o OUT --run RUN`` (see ``tagbert eval --help``) and prints the path of
report.md (Markdown tables, models as columns) and the wall time.
"""
from __future__ import annotations

import argparse
import sys
import time

from tagbert.cli import main as tagbert_main

DEFAULT_MODELS = ["runs/quickstart/model", "minilm", "bag-of-tags", "bag-of-relevant-tags", "random-tagbert"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=DEFAULT_MODELS, help="model folders and baseline names")
    ap.add_argument("--run", default="runs/quickstart", help="run folder (tagsets.parquet, pairs/)")
    ap.add_argument("-o", "--output", default="runs/eval", help="output folder")
    ap.add_argument("--max-bases", type=int, default=3000)
    ap.add_argument("--suites", default=None, help="comma-separated subset of the suites")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    cmd = ["eval", *args.models, "-o", args.output, "--run", args.run, "--max-bases", str(args.max_bases),
           "--seed", str(args.seed)] + (["--suites", args.suites] if args.suites else [])
    print("tagbert " + " ".join(cmd), file=sys.stderr)
    t0 = time.perf_counter()
    rc = tagbert_main(cmd)   # prints the report path
    print(f"wall time: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return rc


if __name__ == "__main__":
    sys.exit(main())
