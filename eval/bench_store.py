"""Embedding-store scale check: write, open and look up a store of N synthetic tagsets.

    python eval/bench_store.py [--n 1000000] [--path /tmp/tagbert-store-bench.parquet]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--path", default="/tmp/tagbert-store-bench.parquet")
    args = ap.parse_args()

    import numpy as np

    from tagbert.inference.store import EmbeddingStore, write_store
    from tagbert.tags import Tagset

    n = args.n
    tagsets = [Tagset([("highway", "residential"), ("ref", str(i))]) for i in range(n)]
    vectors = np.random.default_rng(0).standard_normal((n, 144), dtype=np.float32)
    t = time.perf_counter()
    write_store(args.path, tagsets, vectors)
    print(f"write {n:,} rows: {time.perf_counter() - t:.1f} s ({os.path.getsize(args.path) / 2**20:.0f} MiB)")
    t = time.perf_counter()
    store = EmbeddingStore(args.path)
    print(f"open: {time.perf_counter() - t:.2f} s")
    frame = [f"highway=residential;ref={i}" for i in range(0, n, max(1, n // 300))][:300]
    t = time.perf_counter()
    store.lookup(frame)
    print(f"first lookup (builds the index): {time.perf_counter() - t:.2f} s")
    t = time.perf_counter()
    got = store.lookup(frame)
    print(f"one frame of {len(frame)} tagsets: {1000 * (time.perf_counter() - t):.1f} ms")
    step = max(1, n // 300)
    assert np.array_equal(got[1], vectors[step])
    os.unlink(args.path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
