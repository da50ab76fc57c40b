"""Scale benchmark of the data stages: ``tagbert merge``, pairs and tokenizer on synthetic corpora
of 0.1 M, 1 M and 10 M unique tagsets, each stage's wall time and peak memory.

Not a test. For each size N it generates ``--parts`` part files (per-region extracts in the
``tagbert extract`` format that share some tagsets, as neighboring regions do), then runs each
stage in a fresh subprocess and reads that process's peak RSS (``VmHWM``; DuckDB runs inside
it, so its memory counts too):

* merge: ``tagbert.data.extract.merge`` of the parts into one unique tagsets file (the planet path:
  DuckDB ``GROUP BY`` out of core under ``--memory-limit``); its row count is the size reported;
* pairs: ``build_pairs`` (``PairsConfig(pairs_per_group=--pairs-per-group, hard_negatives=True)``;
  the sampler writes about a thousand rows a second on one core, so the default is 1 pair per group);
* tokenizer: ``train_tokenizer`` (``TokenizerConfig()``: 8,000 tokens, at most
  ``tokenizer.max_texts`` = 1 M training tagsets).

Generation is fast because it recombines pools instead of drawing every tagset: 30,000 draws from
the iD presets (``tagbert/synth/presets.py``, so keys and values follow its preset weights; their
relevant subsets are the bases), every relevant tag of those draws (the extras, one per tagset,
with their frequency in the draws) and 60,000 bundles of irrelevant tags from
``tagbert/synth/irrelevant.py`` (names in many scripts, addresses, import IDs). A candidate tagset
is a base, 30 % of the time one extra whose key the base lacks, and 60 % of the time a bundle
(tags whose key is already there are left out); numpy draws the indices and DuckDB assembles the
rows and writes the parts. 1.02 N candidates give about N unique tagsets (``count`` Zipf
distributed). Relevant groups grow with N (base x extra), so the pairs do too.

``--baseline DIR`` also runs the pairs and tokenizer stages with another tagbert source tree (for
example ``git archive`` of the commit before the streaming rewrite) at sizes up to
``--baseline-max``, in the same run, for a memory comparison.

    nice -n 19 .venv/bin/python eval/bench_scale.py --sizes 100000 1000000 --out bench_scale
    nice -n 19 .venv/bin/python eval/bench_scale.py --sizes 100000 1000000 10000000

The machine is often shared: the load average is printed with the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
POOL = 30_000

CHILD = r"""
import json, resource, sys, time
stage, args, baseline = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3] == "1"
t0 = time.perf_counter()
if stage == "merge":
    from tagbert.data.extract import merge
    report = merge(args["parts"], args["out"], memory_limit=args["memory_limit"])
    report = {"unique_tagsets": report["unique_tagsets"], "objects": report["objects"]}
elif stage == "pairs":
    from tagbert.config import PairsConfig
    from tagbert.data.pairs import build_pairs
    kw = {} if baseline else {"memory_limit": args["memory_limit"]}
    r = build_pairs(args["tagsets"], args["out"], PairsConfig(**args["cfg"]), **kw)
    report = {k: r[k] for k in ("groups", "multi_member_groups", "train_pairs", "validation_pairs")}
else:
    from tagbert.config import TokenizerConfig
    from tagbert.data.tokenizer import train_tokenizer
    r = train_tokenizer(args["tagsets"], args["out"], TokenizerConfig(**args["cfg"]))
    report = {k: r[k] for k in ("train_tagsets", "heldout_tagsets", "unk_rate") if k in r}
seconds = time.perf_counter() - t0
try:  # this process's own high-water mark (Linux): ru_maxrss of an exec'd child starts at its parent's
    peak = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
except OSError:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print("RESULT " + json.dumps({"seconds": seconds, "peak_mb": peak / 1024, "report": report}))
"""


def pools(seed: int = 0):
    """(bases, extras, bundles): lists of tag lists drawn from the presets and the generator."""
    from tagbert.synth.irrelevant import IrrelevantTagGenerator
    from tagbert.relevance import KeyMatcher
    from tagbert.synth.preset_sampler import PresetSampler
    from tagbert.synth.presets import load_presets

    matcher = KeyMatcher.default()
    sampler = PresetSampler(load_presets(), seed=seed)
    generator = IrrelevantTagGenerator(matcher)
    rng = random.Random(seed)
    bases, extras, bundles = [], [], []
    for _ in range(POOL):
        _, ts = sampler.sample(rng)
        rel = matcher.relevant_subset(ts)
        if len(rel):
            bases.append(list(rel.canonical))
            extras.extend(rel.canonical)
        bundle = [(k, v) for k, v in generator.sample(rng, ts) if matcher.is_irrelevant(k)]
        if bundle:
            bundles.append(bundle)
    return bases, extras, bundles


def generate(n: int, folder: Path, parts: int, pool, memory_limit: str, seed: int = 0) -> list[Path]:
    """``parts`` part files with about ``n`` unique tagsets in all."""
    import numpy as np
    import pyarrow as pa

    from tagbert.data.extract_duckdb import session

    bases, extras, bundles = pool
    tag = pa.struct([("k", pa.string()), ("v", pa.string())])

    def table(rows, one=False):
        items = [{"k": k, "v": v} for k, v in rows] if one else [[{"k": k, "v": v} for k, v in r] for r in rows]
        return pa.table({"id": pa.array(np.arange(len(rows)), pa.int64()),
                         "tags" if not one else "tag": pa.array(items, tag if one else pa.list_(tag))})

    rng = np.random.default_rng(seed + n)
    m = int(n * 1.02)
    a = rng.integers(0, len(bases), m)
    e = np.where(rng.random(m) < 0.3, rng.integers(0, len(extras), m), -1)
    b = np.where(rng.random(m) < 0.6, rng.integers(0, len(bundles), m), -1)
    count = np.minimum(rng.zipf(1.8, m), 100_000)
    part = rng.integers(0, parts, m)
    idx = pa.table({"a": a, "e": e, "b": b, "cnt": count, "part": part})
    base_t, extra_t, bundle_t = table(bases), table(extras, one=True), table(bundles)
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    with session(memory_limit=memory_limit, spatial=False, temp_directory=folder / "duckdb-tmp") as con:
        for name, t in (("idx", idx), ("base", base_t), ("extra", extra_t), ("bundle", bundle_t)):
            con.register(f"{name}_arrow", t)
            con.execute(f"CREATE TABLE {name} AS SELECT * FROM {name}_arrow")
            con.unregister(f"{name}_arrow")
        con.execute(f"""
            COPY (
              SELECT list_transform(t, x -> x.k) AS keys, list_transform(t, x -> x.v) AS "values",
                     cnt::BIGINT AS count, cnt::BIGINT AS nodes, 0::BIGINT AS ways, 0::BIGINT AS relations, part
              FROM (
                SELECT idx.cnt, idx.part, list_sort(list_concat(s.with_extra,
                         list_filter(coalesce(bundle.tags, []), x -> NOT list_contains(list_transform(s.with_extra, y -> y.k), x.k)))) AS t
                FROM idx
                JOIN (SELECT idx.rowid AS r, list_concat(base.tags,
                        CASE WHEN extra.tag IS NULL OR list_contains(list_transform(base.tags, y -> y.k), extra.tag.k)
                             THEN [] ELSE [extra.tag] END) AS with_extra
                      FROM idx JOIN base ON idx.a = base.id LEFT JOIN extra ON idx.e = extra.id) s ON s.r = idx.rowid
                LEFT JOIN bundle ON idx.b = bundle.id))
            TO '{folder / "parts"}' (FORMAT parquet, PARTITION_BY (part), COMPRESSION zstd)""")
    shutil.rmtree(folder / "duckdb-tmp", ignore_errors=True)
    return sorted((folder / "parts").rglob("*.parquet"))


def run_stage(stage: str, args: dict, code: Path | None = None) -> dict:
    env = {**os.environ, "PYTHONPATH": str(code or ROOT)}
    proc = subprocess.run([sys.executable, "-c", CHILD, stage, json.dumps(args), "1" if code else "0"],
                          env=env, capture_output=True, text=True, cwd=str(code or ROOT))
    if proc.returncode != 0:
        raise SystemExit(f"{stage} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000, 10_000_000])
    ap.add_argument("--out", type=Path, default=Path("bench_scale"), help="work folder (removed per size)")
    ap.add_argument("--memory-limit", default="1GB", help="DuckDB memory limit of merge and pairs")
    ap.add_argument("--parts", type=int, default=8)
    ap.add_argument("--pairs-per-group", type=int, default=1)
    ap.add_argument("--baseline", type=Path, default=None, help="another tagbert source tree to compare")
    ap.add_argument("--baseline-max", type=int, default=100_000)
    ap.add_argument("--keep", action="store_true", help="keep each size's files")
    args = ap.parse_args(argv)

    t_all = time.perf_counter()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"load average {os.getloadavg()[0]:.2f}; DuckDB memory limit {args.memory_limit}", flush=True)
    t = time.perf_counter()
    pool = pools()
    print(f"pools: {len(pool[0]):,} bases, {len(pool[1]):,} extras, {len(pool[2]):,} bundles "
          f"({time.perf_counter() - t:.1f} s)", flush=True)
    results = []
    for n in args.sizes:
        folder = args.out / f"n{n}"
        t = time.perf_counter()
        parts = generate(n, folder, args.parts, pool, args.memory_limit)
        gen_s = time.perf_counter() - t
        tagsets = folder / "tagsets.parquet"
        row = {"n": n, "generate_s": gen_s}
        row["merge"] = run_stage("merge", {"parts": [str(p) for p in parts], "out": str(tagsets),
                                           "memory_limit": args.memory_limit})
        row["unique"] = row["merge"]["report"]["unique_tagsets"]
        pairs_cfg = {"pairs_per_group": args.pairs_per_group, "hard_negatives": True}
        row["pairs"] = run_stage("pairs", {"tagsets": str(tagsets), "out": str(folder / "pairs"), "cfg": pairs_cfg,
                                           "memory_limit": args.memory_limit})
        row["tokenizer"] = run_stage("tokenizer", {"tagsets": str(tagsets), "out": str(folder / "tokenizer"), "cfg": {}})
        if args.baseline and n <= args.baseline_max:
            for stage, cfg in (("pairs", pairs_cfg), ("tokenizer", {})):
                row[f"baseline {stage}"] = run_stage(stage, {"tagsets": str(tagsets), "out": str(folder / f"base-{stage}"),
                                                             "cfg": cfg}, code=args.baseline)
        results.append(row)
        print(f"\nN={n:,}: {row['unique']:,} unique tagsets from {len(parts)} parts (generated in {gen_s:.0f} s); "
              f"load average {os.getloadavg()[0]:.2f}", flush=True)
        for stage in [k for k in row if isinstance(row[k], dict)]:
            r = row[stage]
            print(f"  {stage:<19} {r['seconds']:8.1f} s  {r['peak_mb']:7.0f} MB  {json.dumps(r['report'])}", flush=True)
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)

    stages = ["merge", "pairs", "tokenizer"]
    print("\n| unique tagsets | " + " | ".join(f"{s} s | {s} peak MB" for s in stages) + " |")
    print("| ---: |" + " ---: | ---: |" * len(stages))
    for row in results:
        print(f"| {row['unique']:,} | " + " | ".join(f"{row[s]['seconds']:.1f} | {row[s]['peak_mb']:.0f}" for s in stages) + " |")
    for prev, row in zip(results, results[1:]):
        ratio = row["unique"] / prev["unique"]
        print(f"{prev['unique']:,} -> {row['unique']:,} tagsets (x{ratio:.1f}): time x "
              + ", ".join(f"{s} {row[s]['seconds'] / prev[s]['seconds']:.1f}" for s in stages)
              + "; peak memory x " + ", ".join(f"{s} {row[s]['peak_mb'] / prev[s]['peak_mb']:.2f}" for s in stages))
    for row in results:
        for stage in ("pairs", "tokenizer"):
            if f"baseline {stage}" in row:
                b, r = row[f"baseline {stage}"], row[stage]
                print(f"baseline {stage} at {row['unique']:,}: {b['seconds']:.1f} s, {b['peak_mb']:.0f} MB "
                      f"(this tree: {r['seconds']:.1f} s, {r['peak_mb']:.0f} MB)")
    print(f"\ntotal wall time {time.perf_counter() - t_all:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
