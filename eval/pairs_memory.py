"""Peak memory of `build_pairs`, phase by phase: the process's RSS sampled every 50 ms while each
stage of the streaming build runs (pass 1 over the corpus, the DuckDB sort into groups, the value
counts, sampling split by split; "after_X" is the time between stage X and the next), and what the
capped sampler state holds.

    python eval/bench_scale.py --sizes 10000000 --out /tmp/scale --keep   # makes the corpus
    python eval/pairs_memory.py /tmp/scale/n10000000/tagsets.parquet --memory-limit 512MB

One pair per group with hard negatives, as bench_scale.py times it.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench_loss_memory import _rss_mib  # eval/ is this script's folder, so it is on sys.path

PHASES = ("_members_file", "_group_members", "_value_counts", "_iter_groups")


def _rss_mb() -> int:
    return int(_rss_mib())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tagsets", help="a tagsets.parquet (tagbert extract / merge output)")
    ap.add_argument("--memory-limit", default="1GB", help="DuckDB memory limit of the sort (default 1GB)")
    ap.add_argument("-o", "--out", default=None, help="pairs folder to write (default: a temporary one)")
    args = ap.parse_args()
    if not Path("/proc/self/status").exists():
        sys.exit("pairs_memory.py reads the RSS from /proc (Linux only)")

    import pyarrow as pa

    import tagbert.data.pairs as P
    from tagbert.config import PairsConfig

    phase, peaks = ["start"], {}

    def watch():
        while True:
            peaks[phase[0]] = max(peaks.get(phase[0], 0), _rss_mb())
            time.sleep(0.05)

    threading.Thread(target=watch, daemon=True).start()

    def wrap(name):
        orig = getattr(P, name)

        def run(*a, **k):
            if name == "_iter_groups":  # a generator: the split's sampling runs while it is read
                phase[0] = f"sampling {a[1]}"
                return orig(*a, **k)
            phase[0] = name
            out = orig(*a, **k)
            phase[0] = "after" + name
            print(f"{name}: done, RSS {_rss_mb()} MB, Arrow pool peak {pa.default_memory_pool().max_memory() >> 20} MB",
                  flush=True)
            if name == "_group_members":
                for part in ("donors", "tags", "names"):
                    for split, kept in out[part].items():
                        strings = sum(map(sys.getsizeof, kept.items_)) >> 20
                        print(f"  capped state {part} {split}: {len(kept.items_):,} items, {strings} MB of strings")
            return out
        setattr(P, name, run)

    for name in PHASES:
        wrap(name)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="pairs-memory-")) / "pairs"
    t = time.perf_counter()
    P.build_pairs(args.tagsets, out, PairsConfig(pairs_per_group=1, hard_negatives=True), memory_limit=args.memory_limit)
    print(f"build_pairs: {time.perf_counter() - t:.1f} s; peak RSS per phase (MB): {json.dumps(peaks)}")
    print(f"peak RSS: {max(peaks.values())} MB (DuckDB memory limit {args.memory_limit})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
