"""Benchmark ``tagbert extract``'s two readers against osmium-tool on the same (larger) PBF file.

Not a test. Builds ``bench_data/helsinki-x{N}.osm.pbf`` once (the bundled Helsinki extract copied N
times with shifted IDs, so the file stays sorted and valid; way node refs and relation members are
shifted too), then times, best of ``--repeat`` runs each, in one process:

* ``extract(FILE, OUT, reader="duckdb", threads=T)`` for T = 1 and 2 (DuckDB's ``ST_ReadOSM`` and
  a ``GROUP BY`` inside DuckDB; what ``tagbert extract`` runs on PBF files);
* ``extract(FILE, OUT, reader="pyosmium")`` (libosmium's reader, counting in a Python dict);
* ``osmium cat FILE -o /dev/null -f opl -O`` (decode + write every object as text), with
  ``OSMIUM_POOL_THREADS`` = 1 and 2;
* ``osmium tags-count FILE`` (decode + count every tag in C++);

(the runs alternate, so a change in the machine's load hits all alike) and prints objects/second
for each (all objects in the file: every tool reads all of them), each one's time as a ratio of
the DuckDB reader's (2 threads), and both readers' peak memory in a fresh process. It checks that
both readers wrote byte-identical Parquet files. osmium-tool rows are left out if it is missing.

    .venv/bin/python eval/bench_extract.py                 # 100 copies: 3.0 M objects, 68 MB
    .venv/bin/python eval/bench_extract.py --copies 300    # 9.0 M objects

The machine is often shared: the load average is printed with the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import osmium
from osmium.osm import mutable

from tagbert.data.extract import extract
from tagbert.files.atomic import atomic_path
from tagbert.files.bundled import bundled_osm_files

ROOT = Path(__file__).resolve().parents[1]


def build_bench_pbf(src: Path, dest: Path, copies: int) -> Path:
    """Write ``copies`` copies of ``src`` into one sorted PBF; copy ``c`` adds ``c * stride`` to
    every id and reference (stride: a power of ten above the largest id in ``src``)."""
    nodes, ways, rels = [], [], []
    for o in osmium.FileProcessor(str(src)):
        tags = dict(o.tags)
        if o.is_node():
            nodes.append((o.id, o.version, o.timestamp, (o.location.lon, o.location.lat), tags))
        elif o.is_way():
            ways.append((o.id, o.version, o.timestamp, [n.ref for n in o.nodes], tags))
        elif o.is_relation():
            rels.append((o.id, o.version, o.timestamp, [(m.type, m.ref, m.role) for m in o.members], tags))
    max_id = max(x[0] for x in nodes + ways + rels)
    stride = 10 ** len(str(max_id))
    header = osmium.io.Header()
    header.set("generator", f"tagbert eval/bench_extract.py ({copies} x {src.name})")
    with atomic_path(dest) as tmp:  # a temporary name, renamed to dest when complete
        out = osmium.io.File(str(tmp), "pbf")  # explicit format: the temporary name ends in .tmp
        with osmium.SimpleWriter(out, overwrite=True, header=header) as w:
            for c in range(copies):
                off = c * stride
                for i, v, ts, loc, tags in nodes:
                    w.add_node(mutable.Node(id=i + off, version=v, timestamp=ts, location=loc, tags=tags))
            for c in range(copies):
                off = c * stride
                for i, v, ts, refs, tags in ways:
                    w.add_way(mutable.Way(id=i + off, version=v, timestamp=ts,
                                          nodes=[r + off for r in refs], tags=tags))
            for c in range(copies):
                off = c * stride
                for i, v, ts, members, tags in rels:
                    w.add_relation(mutable.Relation(id=i + off, version=v, timestamp=ts,
                                                    members=[(t, r + off, role) for t, r, role in members],
                                                    tags=tags))
    return dest


def file_counts(path: Path) -> dict:
    """Objects of each type in the file, tagged or not (libosmium's reader)."""
    counts = {"nodes": 0, "ways": 0, "relations": 0}
    for o in osmium.FileProcessor(str(path), osmium.osm.NODE | osmium.osm.WAY | osmium.osm.RELATION):
        counts["nodes" if o.is_node() else "ways" if o.is_way() else "relations"] += 1
    return counts


def peak_rss_mb(bench: Path, out: Path, reader: str) -> float:
    """Peak resident memory of a fresh process that runs one extraction with ``reader`` (Python +
    the reader's buffers + its table of unique tagsets)."""
    code = ("import resource, sys\n"
            "from tagbert.data.extract import extract\n"
            "extract([sys.argv[1]], sys.argv[2], progress=False, reader=sys.argv[3])\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n")
    res = subprocess.run([sys.executable, "-c", code, str(bench), str(out), reader], check=True,
                         capture_output=True, text=True)
    return int(res.stdout.split()[-1]) / 1024


def best_times(repeat: int, runs: dict) -> dict[str, float]:
    """Best wall time of each run; the runs alternate (a, b, c, a, b, c, ...) so that a change in
    the machine's load hits all of them alike."""
    best = {name: float("inf") for name in runs}
    for _ in range(repeat):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--copies", type=int, default=100, help="copies of the Helsinki extract (default 100)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per tool; the best is reported (default 3)")
    ap.add_argument("--data-dir", default=str(ROOT / "bench_data"), help="cache folder (git-ignored)")
    ap.add_argument("--rebuild", action="store_true", help="rebuild the benchmark file")
    args = ap.parse_args(argv)
    has_osmium = shutil.which("osmium") is not None
    if not has_osmium:
        print("bench_extract: osmium-tool is not installed (apt-get install osmium-tool); its rows are left out",
              file=sys.stderr)

    src = next(p for p in bundled_osm_files() if p.name == "helsinki.osm.pbf")
    bench = Path(args.data_dir) / f"helsinki-x{args.copies}.osm.pbf"
    if args.rebuild or not bench.exists():
        t0 = time.perf_counter()
        build_bench_pbf(src, bench, args.copies)
        print(f"built {bench} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    counts = file_counts(bench)
    objects = sum(counts.values())

    with tempfile.TemporaryDirectory() as tmp:
        outs = {name: Path(tmp) / f"{name}.parquet" for name in ("duckdb-1", "duckdb-2", "pyosmium")}
        stats = {}

        def tagbert(name, **kw):
            return lambda: stats.__setitem__(name, extract([bench], outs[name], progress=False, **kw))

        def osmium_cmd(cmd, threads=None):
            env = dict(os.environ, **({"OSMIUM_POOL_THREADS": str(threads)} if threads else {}))
            return lambda: subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)

        runs = {"tagbert extract, DuckDB reader, 1 thread": tagbert("duckdb-1", reader="duckdb", threads=1),
                "tagbert extract, DuckDB reader, 2 threads": tagbert("duckdb-2", reader="duckdb", threads=2),
                "tagbert extract, pyosmium reader": tagbert("pyosmium", reader="pyosmium")}
        if has_osmium:
            cat = ["osmium", "cat", str(bench), "-o", "/dev/null", "-f", "opl", "-O"]
            runs["osmium cat -f opl, 1 pool thread"] = osmium_cmd(cat, 1)
            runs["osmium cat -f opl, 2 pool threads"] = osmium_cmd(cat, 2)
            runs["osmium tags-count"] = osmium_cmd(["osmium", "tags-count", str(bench)])
        load_before = os.getloadavg()
        best = best_times(args.repeat, runs)
        load_after = os.getloadavg()
        identical = outs["duckdb-1"].read_bytes() == outs["duckdb-2"].read_bytes() == outs["pyosmium"].read_bytes()
        rss = {r: peak_rss_mb(bench, Path(tmp) / f"rss-{r}.parquet", r) for r in ("duckdb", "pyosmium")}

    ref_name = "tagbert extract, DuckDB reader, 2 threads"
    ref = best[ref_name]
    tagged, unique = stats["duckdb-2"]["objects"], stats["duckdb-2"]["unique_tagsets"]
    result = {
        "file": str(bench), "size_mb": round(bench.stat().st_size / 1e6, 1), "objects": objects, **counts,
        "tagged_objects": tagged, "unique_tagsets": unique, "best_of": args.repeat,
        "seconds": {k: round(v, 2) for k, v in best.items()},
        "time_vs_duckdb_2_threads": {k: round(v / ref, 2) for k, v in best.items()},
        "outputs_byte_identical": identical, "peak_rss_mb": {k: round(v) for k, v in rss.items()},
        "cpus": os.cpu_count(), "loadavg_1min_before_after": [round(load_before[0], 2), round(load_after[0], 2)],
        "python": platform.python_version(),
    }
    w = max(map(len, best))
    print(f"{bench.name}: {objects:,} objects ({counts['nodes']:,} nodes, {counts['ways']:,} ways, "
          f"{counts['relations']:,} relations), {tagged:,} tagged, {unique:,} unique tagsets")
    for name, t in best.items():
        print(f"  {name:<{w}}  {t:7.2f} s  {objects / t / 1e6:6.2f} M objects/s  ({t / ref:.2f}x the DuckDB reader's time)")
    if has_osmium:
        cat2 = best["osmium cat -f opl, 2 pool threads"]
        print(f"  tagbert extract (DuckDB, 2 threads) takes {ref / cat2:.2f}x the time of osmium cat -f opl "
              f"(2 threads) and {ref / best['tagbert extract, pyosmium reader']:.2f}x that of the pyosmium reader")
    print(f"  outputs byte-identical: {identical}; peak memory (fresh process): DuckDB reader {rss['duckdb']:.0f} MB, "
          f"pyosmium reader {rss['pyosmium']:.0f} MB (best of {args.repeat}; {os.cpu_count()} CPUs, "
          f"load {load_before[0]:.2f} -> {load_after[0]:.2f})")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
