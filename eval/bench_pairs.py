"""Pair-sampling speed: ``build_pairs`` on the bundled tagsets, this tree against another tagbert
source tree, in one run.

Not a test. Each build runs in a fresh process (the tree on ``PYTHONPATH``), alternating between
the two trees ``--repeat`` times, so that load on a shared machine hits both alike; the time is
``build_pairs`` alone (imports and the extract excluded). Prints each tree's times, their medians
and the ratio. Both trees must write the same bytes (``tests/test_scale.py``); this only times.

    git worktree add /tmp/tagbert-before <commit>
    .venv/bin/python eval/bench_pairs.py --baseline /tmp/tagbert-before
    .venv/bin/python eval/bench_pairs.py --baseline /tmp/tagbert-before --config configs/base.yaml

``--config`` takes a run config's ``pairs`` section and, where it asks for generated irrelevant
tags, the generator of its ``data`` section (as ``tagbert prepare`` does); without it,
``PairsConfig(pairs_per_group=20, hard_negatives=True)``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, tempfile, time
from pathlib import Path
tagsets, config = sys.argv[1], sys.argv[2]
from tagbert.config import PairsConfig, load_config
from tagbert.data.pairs import build_pairs
generator = None
if config:
    from tagbert.data.corpus import irrelevant_generator
    run = load_config(config)
    cfg = run.pairs
    if cfg.generated_irrelevant or cfg.anchor_irrelevant:
        generator = irrelevant_generator(run.data)
else:
    cfg = PairsConfig(pairs_per_group=20, hard_negatives=True)
out = Path(tempfile.mkdtemp()) / "pairs"
t = time.perf_counter()
report = build_pairs(tagsets, out, cfg, generator=generator)
print("RESULT " + json.dumps({"seconds": time.perf_counter() - t, "rows": report["train_pairs"] + report["validation_pairs"]}))
"""


def run_once(tree: Path, tagsets: Path, config: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run([sys.executable, "-c", CHILD, str(tagsets), config], env=env, cwd=tree,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"build_pairs failed in {tree}:\n{proc.stderr[-2000:]}")
    line = next(x for x in proc.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", type=Path, required=True, help="another tagbert source tree")
    ap.add_argument("--config", default="", help="a run config whose pairs section to use")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from tagbert.data.extract import extract

    config = str(Path(args.config).resolve()) if args.config else ""
    with tempfile.TemporaryDirectory() as tmp:
        tagsets = Path(tmp) / "tagsets.parquet"
        extract(["bundled"], tagsets, progress=False)
        times: dict[str, list[float]] = {"this tree": [], "baseline": []}
        rows = {}
        for _ in range(args.repeat):
            for name, tree in (("baseline", args.baseline.resolve()), ("this tree", ROOT)):
                r = run_once(tree, tagsets, config)
                times[name].append(r["seconds"])
                rows[name] = r["rows"]
    print(f"build_pairs on the bundled tagsets, {args.config or 'PairsConfig(pairs_per_group=20, hard_negatives=True)'}, "
          f"{args.repeat} runs each, alternating; load average {os.getloadavg()[0]:.2f}")
    for name, ts in times.items():
        print(f"  {name:10s} {rows[name]:,} rows  " + "  ".join(f"{t:.2f}" for t in ts) + f"  median {statistics.median(ts):.2f} s")
    ratio = statistics.median(times["baseline"]) / statistics.median(times["this tree"])
    print(f"  this tree is {ratio:.2f}x the baseline's speed")


if __name__ == "__main__":
    main()
